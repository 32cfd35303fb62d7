//! A CDR (XCDR1, little endian, ROS 2's encoding) reader for serde, written here because the
//! `cdr` crate allocates whatever length a string or byte sequence declares before it checks
//! the input holds it: a corrupt log could ask for 4 GiB. Every length here is checked against
//! the bytes left first. Writing stays with the `cdr` crate.

use serde::de::{self, DeserializeSeed, SeqAccess, Visitor};

#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    #[error("{0}")]
    Message(String),
    #[error("cut short at byte {at}: {what} needs {need} more bytes, {left} left")]
    CutShort {
        at: usize,
        what: &'static str,
        need: usize,
        left: usize,
    },
    #[error("not CDR little endian (encapsulation {0:02x?})")]
    Encapsulation([u8; 4]),
    #[error("byte {at}: a string is not UTF-8 or lacks its NUL")]
    BadString { at: usize },
    #[error("byte {at}: {what}")]
    Unsupported { at: usize, what: &'static str },
}

impl de::Error for CdrError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        CdrError::Message(msg.to_string())
    }
}

/// Decodes one message: the 4-byte encapsulation header (CDR little endian), then the data.
pub fn from_bytes<T: de::DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    let head: [u8; 4] =
        bytes
            .get(..4)
            .and_then(|h| h.try_into().ok())
            .ok_or(CdrError::CutShort {
                at: 0,
                what: "the encapsulation header",
                need: 4,
                left: bytes.len(),
            })?;
    if head[..2] != [0, 1] {
        return Err(CdrError::Encapsulation(head));
    }
    let mut d = Reader {
        data: &bytes[4..],
        at: 0,
    };
    T::deserialize(&mut d)
}

struct Reader<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], CdrError> {
        let left = self.data.len() - self.at;
        if n > left {
            return Err(CdrError::CutShort {
                at: self.at + 4,
                what,
                need: n,
                left,
            });
        }
        let s = &self.data[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    /// Primitives are aligned to their size from the start of the data.
    fn aligned<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], CdrError> {
        let pad = (N - self.at % N) % N;
        self.take(pad, what)?;
        Ok(self.take(N, what)?.try_into().expect("N bytes"))
    }

    fn len(&mut self) -> Result<usize, CdrError> {
        Ok(u32::from_le_bytes(self.aligned::<4>("a length")?) as usize)
    }

    fn string(&mut self) -> Result<String, CdrError> {
        let n = self.len()?;
        let at = self.at + 4;
        let raw = self.take(n, "a string")?;
        match raw.split_last() {
            Some((0, text)) => std::str::from_utf8(text)
                .map(str::to_string)
                .map_err(|_| CdrError::BadString { at }),
            // An empty string is written as length 1 and a NUL; some writers use length 0.
            None => Ok(String::new()),
            Some(_) => Err(CdrError::BadString { at }),
        }
    }
}

macro_rules! primitive {
    ($method:ident, $visit:ident, $t:ty, $n:literal) => {
        fn $method<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CdrError> {
            v.$visit(<$t>::from_le_bytes(self.aligned::<$n>(stringify!($t))?))
        }
    };
}

impl<'de> de::Deserializer<'de> for &mut Reader<'_> {
    type Error = CdrError;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, CdrError> {
        Err(CdrError::Unsupported {
            at: self.at + 4,
            what: "CDR is not self-describing",
        })
    }

    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CdrError> {
        v.visit_bool(self.take(1, "bool")?[0] != 0)
    }

    primitive!(deserialize_i8, visit_i8, i8, 1);
    primitive!(deserialize_u8, visit_u8, u8, 1);
    primitive!(deserialize_i16, visit_i16, i16, 2);
    primitive!(deserialize_u16, visit_u16, u16, 2);
    primitive!(deserialize_i32, visit_i32, i32, 4);
    primitive!(deserialize_u32, visit_u32, u32, 4);
    primitive!(deserialize_i64, visit_i64, i64, 8);
    primitive!(deserialize_u64, visit_u64, u64, 8);
    primitive!(deserialize_f32, visit_f32, f32, 4);
    primitive!(deserialize_f64, visit_f64, f64, 8);

    fn deserialize_char<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CdrError> {
        v.visit_char(self.take(1, "char")?[0] as char)
    }

    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CdrError> {
        v.visit_string(self.string()?)
    }

    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CdrError> {
        v.visit_string(self.string()?)
    }

    fn deserialize_bytes<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CdrError> {
        let n = self.len()?;
        v.visit_bytes(self.take(n, "a byte sequence")?)
    }

    fn deserialize_byte_buf<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CdrError> {
        let n = self.len()?;
        v.visit_byte_buf(self.take(n, "a byte sequence")?.to_vec())
    }

    fn deserialize_option<V: Visitor<'de>>(self, _: V) -> Result<V::Value, CdrError> {
        Err(CdrError::Unsupported {
            at: self.at + 4,
            what: "no optional fields in ROS 2 messages",
        })
    }

    fn deserialize_unit<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CdrError> {
        v.visit_unit()
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        v: V,
    ) -> Result<V::Value, CdrError> {
        v.visit_unit()
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        v: V,
    ) -> Result<V::Value, CdrError> {
        v.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CdrError> {
        let n = self.len()?;
        // Each element takes at least a byte: a length the rest cannot hold is corrupt (and
        // serde's Vec preallocates only a bounded amount anyway).
        if n > self.data.len() - self.at {
            return Err(CdrError::CutShort {
                at: self.at + 4,
                what: "a sequence",
                need: n,
                left: self.data.len() - self.at,
            });
        }
        v.visit_seq(Elements { r: self, left: n })
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, n: usize, v: V) -> Result<V::Value, CdrError> {
        v.visit_seq(Elements { r: self, left: n })
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        n: usize,
        v: V,
    ) -> Result<V::Value, CdrError> {
        v.visit_seq(Elements { r: self, left: n })
    }

    fn deserialize_map<V: Visitor<'de>>(self, _: V) -> Result<V::Value, CdrError> {
        Err(CdrError::Unsupported {
            at: self.at + 4,
            what: "no maps in ROS 2 messages",
        })
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, CdrError> {
        v.visit_seq(Elements {
            r: self,
            left: fields.len(),
        })
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _: &'static str,
        _: &'static [&'static str],
        _: V,
    ) -> Result<V::Value, CdrError> {
        Err(CdrError::Unsupported {
            at: self.at + 4,
            what: "no enums in ROS 2 messages",
        })
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, _: V) -> Result<V::Value, CdrError> {
        Err(CdrError::Unsupported {
            at: self.at + 4,
            what: "CDR has no field names",
        })
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CdrError> {
        self.deserialize_any(v)
    }

    fn is_human_readable(&self) -> bool {
        false
    }
}

struct Elements<'r, 'a> {
    r: &'r mut Reader<'a>,
    left: usize,
}

impl<'de> SeqAccess<'de> for Elements<'_, '_> {
    type Error = CdrError;

    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, CdrError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        seed.deserialize(&mut *self.r).map(Some)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.left)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::ros::{self, Header, MarkerArray, PointCloud2, Time};

    #[test]
    fn reads_what_the_cdr_crate_writes() {
        let h = Header {
            stamp: Time { sec: 5, nanosec: 7 },
            frame_id: "world".into(),
        };
        assert_eq!(from_bytes::<Header>(&ros::encode(&h)).unwrap(), h);
        let c = PointCloud2 {
            header: h.clone(),
            width: 2,
            height: 1,
            data: vec![1, 2, 3],
            is_dense: true,
            ..Default::default()
        };
        assert_eq!(from_bytes::<PointCloud2>(&ros::encode(&c)).unwrap(), c);
        let m = MarkerArray {
            markers: vec![Default::default(); 3],
        };
        assert_eq!(from_bytes::<MarkerArray>(&ros::encode(&m)).unwrap(), m);
    }

    #[test]
    fn a_huge_declared_length_is_an_error_not_an_allocation() {
        // A Header whose frame_id claims 4 GiB.
        let mut b = vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0];
        b.extend_from_slice(&u32::MAX.to_le_bytes());
        b.extend_from_slice(b"abc");
        let e = from_bytes::<Header>(&b).unwrap_err();
        assert!(matches!(e, CdrError::CutShort { .. }), "{e}");
        // A sequence of markers claiming 2^32 − 1 elements.
        let mut b = vec![0, 1, 0, 0];
        b.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(from_bytes::<MarkerArray>(&b).is_err());
        assert!(from_bytes::<Header>(&[0, 1]).is_err());
        assert!(matches!(
            from_bytes::<Header>(&[1, 0, 0, 0, 0, 0, 0, 0]).unwrap_err(),
            CdrError::Encapsulation(_)
        ));
    }
}
