//! Serde for large numeric arrays as one run of little-endian bytes: a cache of grids with
//! millions of nodes loads at memory speed instead of one serde call per number.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serializer};

fn from_le<const N: usize, T>(bytes: &[u8], read: fn([u8; N]) -> T) -> Result<Vec<T>, String> {
    if !bytes.len().is_multiple_of(N) {
        return Err(format!(
            "{} bytes is not a whole number of {N}-byte values",
            bytes.len()
        ));
    }
    Ok(bytes
        .chunks_exact(N)
        .map(|c| read(c.try_into().expect("chunks of N")))
        .collect())
}

/// `#[serde(with = "cloud::bulk::u32s")]` on a `Vec<u32>`.
pub mod u32s {
    use super::*;

    pub fn serialize<S: Serializer>(v: &[u32], s: S) -> Result<S::Ok, S::Error> {
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        s.serialize_bytes(&bytes)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u32>, D::Error> {
        let bytes: serde_bytes_like::Bytes = Deserialize::deserialize(d)?;
        from_le(&bytes.0, u32::from_le_bytes).map_err(D::Error::custom)
    }
}

/// `#[serde(with = "cloud::bulk::f32s")]` on a `Vec<f32>`.
pub mod f32s {
    use super::*;

    pub fn serialize<S: Serializer>(v: &[f32], s: S) -> Result<S::Ok, S::Error> {
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        s.serialize_bytes(&bytes)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f32>, D::Error> {
        let bytes: serde_bytes_like::Bytes = Deserialize::deserialize(d)?;
        from_le(&bytes.0, f32::from_le_bytes).map_err(D::Error::custom)
    }
}

/// `#[serde(with = "cloud::bulk::f32_arrays")]` on a `Vec<[f32; N]>` (a feature histogram
/// each): every value in turn.
pub mod f32_arrays {
    use super::*;

    pub fn serialize<S: Serializer, const N: usize>(
        v: &[[f32; N]],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        let flat: Vec<f32> = v.iter().flatten().copied().collect();
        f32s::serialize(&flat, s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<Vec<[f32; N]>, D::Error> {
        let flat = f32s::deserialize(d)?;
        if !flat.len().is_multiple_of(N) {
            return Err(D::Error::custom(format!(
                "{} values is not a whole number of {N}-value arrays",
                flat.len()
            )));
        }
        Ok(flat
            .chunks_exact(N)
            .map(|c| c.try_into().expect("chunks of N"))
            .collect())
    }
}

/// `#[serde(with = "cloud::bulk::points")]` on a `Vec<Point>`: x, y, z of each in turn.
pub mod points {
    use super::*;
    use crate::Point;

    pub fn serialize<S: Serializer>(v: &[Point], s: S) -> Result<S::Ok, S::Error> {
        let xyz: Vec<[f32; 3]> = v.iter().map(|p| p.to_array()).collect();
        f32_arrays::serialize(&xyz, s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Point>, D::Error> {
        let xyz: Vec<[f32; 3]> = f32_arrays::deserialize(d)?;
        Ok(xyz.iter().map(|c| Point::new(c[0], c[1], c[2])).collect())
    }
}

/// A byte string, borrowed where the format allows, owned otherwise.
mod serde_bytes_like {
    use std::borrow::Cow;

    use serde::de::{Error, Visitor};
    use serde::{Deserialize, Deserializer};

    pub struct Bytes<'de>(pub Cow<'de, [u8]>);

    impl<'de> Deserialize<'de> for Bytes<'de> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = Bytes<'de>;
                fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                    f.write_str("a byte string")
                }
                fn visit_borrowed_bytes<E: Error>(self, v: &'de [u8]) -> Result<Self::Value, E> {
                    Ok(Bytes(Cow::Borrowed(v)))
                }
                fn visit_bytes<E: Error>(self, v: &[u8]) -> Result<Self::Value, E> {
                    Ok(Bytes(Cow::Owned(v.to_vec())))
                }
                fn visit_byte_buf<E: Error>(self, v: Vec<u8>) -> Result<Self::Value, E> {
                    Ok(Bytes(Cow::Owned(v)))
                }
            }
            d.deserialize_bytes(V)
        }
    }
}
