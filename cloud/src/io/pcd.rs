//! PCD files as PCL writes them: header v0.7 (v0.6 accepted), `DATA ascii`, `binary` or
//! `binary_compressed` (LZF of the fields one after another, as real sensor files come).

use std::fmt::Write as _;
use std::path::Path;

use super::bytes::{Reader, Scalar};
use super::{read_bytes, write_bytes, FileError, ParseError};
use crate::Point;

/// The encoding of the point records.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PcdEncoding {
    Ascii,
    Binary,
    /// LZF-compressed columns (PCL's `binary_compressed`); written as `binary` when LZF cannot
    /// make the data smaller (PCL refuses to write such a file).
    BinaryCompressed,
}

/// What a PCD file holds: the points (NaN kept, as in organised clouds), the organisation
/// (`width × height`, row after row; `height` 1 for an unorganised cloud), the colour and every
/// other one-value field.
#[derive(Clone, Debug, PartialEq)]
pub struct PcdData {
    pub points: Vec<Point>,
    pub width: usize,
    pub height: usize,
    /// Packed colour per point, 0xAARRGGBB (alpha 0 from an `rgb` field), from `rgba` or `rgb`
    /// whether stored as a float's bits (PCL's usual) or as an unsigned integer.
    pub colors: Option<Vec<u32>>,
    /// Every other field of one value per point, by name, in file order (`label`, `intensity`, …).
    pub scalars: Vec<(String, Vec<f64>)>,
}

impl PcdData {
    /// An unorganised cloud of just points.
    pub fn from_points(points: Vec<Point>) -> Self {
        Self {
            width: points.len(),
            height: 1,
            points,
            colors: None,
            scalars: Vec::new(),
        }
    }

    /// Whether the points are an image (`height` > 1), row after row.
    pub fn is_organised(&self) -> bool {
        self.height > 1
    }

    /// The values of a scalar field by name.
    pub fn scalar(&self, name: &str) -> Option<&[f64]> {
        self.scalars
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
}

/// The most points a file may declare: 200 million, two orders of magnitude above a dense lidar
/// map, far below what would exhaust memory (a point costs 12 bytes here, more with fields).
pub const MAX_POINTS: usize = 200_000_000;

struct Field {
    name: String,
    scalar: Scalar,
    count: usize,
}

pub fn read_pcd(path: &Path) -> Result<PcdData, FileError> {
    let bytes = read_bytes(path)?;
    parse_pcd(&bytes).map_err(|e| FileError::parse(path, e))
}

fn parse_count(value: &str, line: usize, key: &str) -> Result<usize, ParseError> {
    value.parse::<usize>().map_err(|_| {
        ParseError::line(
            line,
            format!("{key} must be a non-negative integer, got {value:?}"),
        )
    })
}

/// Parses a whole PCD file held in memory.
pub fn parse_pcd(data: &[u8]) -> Result<PcdData, ParseError> {
    let mut r = Reader::new(data);
    let mut names: Option<Vec<String>> = None;
    let mut sizes: Option<Vec<usize>> = None;
    let mut types: Option<Vec<char>> = None;
    let mut counts: Option<Vec<usize>> = None;
    let (mut width, mut height, mut points_declared) = (None, None, None);
    let encoding;
    let data_line;
    loop {
        let line_no = r.line;
        let Some(line) = r.next_line()? else {
            return Err(ParseError::line(line_no, "header ends without a DATA line"));
        };
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut words = line.split_whitespace();
        let key = words.next().unwrap_or_default().to_ascii_uppercase();
        let values: Vec<&str> = words.collect();
        match key.as_str() {
            "VERSION" | "VIEWPOINT" => {}
            "FIELDS" => names = Some(values.iter().map(|s| s.to_string()).collect()),
            "SIZE" => {
                sizes = Some(
                    values
                        .iter()
                        .map(|v| parse_count(v, line_no, "SIZE"))
                        .collect::<Result<_, _>>()?,
                )
            }
            "TYPE" => {
                let mut t = Vec::new();
                for v in &values {
                    match *v {
                        "F" | "I" | "U" => t.push(v.chars().next().unwrap_or('F')),
                        other => {
                            return Err(ParseError::line(
                                line_no,
                                format!("TYPE must be F, I or U, got {other:?}"),
                            ))
                        }
                    }
                }
                types = Some(t);
            }
            "COUNT" => {
                counts = Some(
                    values
                        .iter()
                        .map(|v| parse_count(v, line_no, "COUNT"))
                        .collect::<Result<_, _>>()?,
                )
            }
            "WIDTH" => {
                width = Some(parse_count(
                    values.first().unwrap_or(&""),
                    line_no,
                    "WIDTH",
                )?)
            }
            "HEIGHT" => {
                height = Some(parse_count(
                    values.first().unwrap_or(&""),
                    line_no,
                    "HEIGHT",
                )?)
            }
            "POINTS" => {
                points_declared = Some(parse_count(
                    values.first().unwrap_or(&""),
                    line_no,
                    "POINTS",
                )?)
            }
            "DATA" => {
                encoding = match values.first().copied() {
                    Some("ascii") => PcdEncoding::Ascii,
                    Some("binary") => PcdEncoding::Binary,
                    Some("binary_compressed") => PcdEncoding::BinaryCompressed,
                    other => {
                        return Err(ParseError::line(
                            line_no,
                            format!("unknown DATA encoding {other:?}"),
                        ))
                    }
                };
                data_line = line_no;
                break;
            }
            other => {
                return Err(ParseError::line(
                    line_no,
                    format!("unknown header keyword {other:?}"),
                ))
            }
        }
    }
    let names = names.ok_or_else(|| ParseError::line(data_line, "header has no FIELDS line"))?;
    let sizes = sizes.ok_or_else(|| ParseError::line(data_line, "header has no SIZE line"))?;
    let types = types.ok_or_else(|| ParseError::line(data_line, "header has no TYPE line"))?;
    let counts = counts.unwrap_or_else(|| vec![1; names.len()]);
    if sizes.len() != names.len() || types.len() != names.len() || counts.len() != names.len() {
        return Err(ParseError::line(
            data_line,
            format!(
                "FIELDS has {} entries but SIZE has {}, TYPE {}, COUNT {}",
                names.len(),
                sizes.len(),
                types.len(),
                counts.len()
            ),
        ));
    }
    let mut fields = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let scalar = match (types[i], sizes[i]) {
            ('F', 4) => Scalar::F32,
            ('F', 8) => Scalar::F64,
            ('I', 1) => Scalar::I8,
            ('I', 2) => Scalar::I16,
            ('I', 4) => Scalar::I32,
            ('I', 8) => Scalar::I64,
            ('U', 1) => Scalar::U8,
            ('U', 2) => Scalar::U16,
            ('U', 4) => Scalar::U32,
            ('U', 8) => Scalar::U64,
            (t, s) => {
                return Err(ParseError::line(
                    data_line,
                    format!("field {name:?}: TYPE {t} with SIZE {s} is not valid"),
                ))
            }
        };
        if counts[i] == 0 {
            return Err(ParseError::line(
                data_line,
                format!("field {name:?} has COUNT 0"),
            ));
        }
        fields.push(Field {
            name: name.clone(),
            scalar,
            count: counts[i],
        });
    }
    let values_per_point = fields.iter().try_fold(0usize, |acc, f| {
        acc.checked_add(f.count)
            .ok_or_else(|| ParseError::line(data_line, "COUNT: the values per point overflow"))
    })?;
    let width = width.ok_or_else(|| ParseError::line(data_line, "header has no WIDTH line"))?;
    let height = height.unwrap_or(1);
    let n = width
        .checked_mul(height)
        .ok_or_else(|| ParseError::line(data_line, "WIDTH × HEIGHT overflows"))?;
    if let Some(p) = points_declared {
        if p != n {
            return Err(ParseError::line(
                data_line,
                format!("POINTS {p} differs from WIDTH × HEIGHT = {n}"),
            ));
        }
    }
    // Every value takes at least a byte of data: a larger COUNT is a corrupt header (and would
    // ask for a buffer of that many values).
    if n > 0 && values_per_point > r.remaining().len() {
        return Err(ParseError::line(
            data_line,
            format!(
                "COUNT: a point of {values_per_point} values is longer than the {} bytes of \
                 data after the header",
                r.remaining().len()
            ),
        ));
    }
    // x, y and z take their field's first value; colour and scalars are one-value fields.
    let named = |name: &str| fields.iter().position(|f| f.name == name);
    let field_index = |name: &str| named(name).filter(|&f| fields[f].count == 1);
    let (Some(fx), Some(fy), Some(fz)) = (named("x"), named("y"), named("z")) else {
        return Err(ParseError::line(
            data_line,
            "FIELDS must include x, y and z",
        ));
    };
    // Bytes per point; checked, since an empty cloud (WIDTH 0) bounds no COUNT by the data.
    let record = fields
        .iter()
        .try_fold(0usize, |acc, f| {
            f.count
                .checked_mul(f.scalar.size())
                .and_then(|b| acc.checked_add(b))
        })
        .ok_or_else(|| ParseError::line(data_line, "COUNT × SIZE: the bytes per point overflow"))?;
    if n > MAX_POINTS {
        return Err(ParseError::line(
            data_line,
            format!("{n} points: more than the {MAX_POINTS} this reader takes"),
        ));
    }
    let body = match encoding {
        PcdEncoding::Ascii => Body::Ascii(parse_ascii_body(&mut r, n, values_per_point)?),
        PcdEncoding::Binary => {
            let needed = record
                .checked_mul(n)
                .ok_or_else(|| ParseError::line(data_line, "data size overflows"))?;
            let bytes = r.take(
                needed,
                &format!("binary data of {n} points × {record} bytes"),
            )?;
            Body::Interleaved(bytes.to_vec())
        }
        PcdEncoding::BinaryCompressed => {
            Body::Columnar(decompress_body(&mut r, n, record, data_line)?)
        }
    };
    let layout = Layout::new(&fields, n, record);
    // Each field a column at a time: from ascii's values, or in one pass down its bytes.
    let short = || ParseError::line(data_line, "the data is shorter than its header says");
    let column = |f: usize| -> Result<Vec<f64>, ParseError> {
        let scalar = fields[f].scalar;
        layout
            .column(&body, &fields, f, n, |v| v, |b| scalar.decode(b, true))
            .ok_or_else(short)
    };
    let coordinate = |f: usize| -> Result<Vec<f32>, ParseError> {
        let scalar = fields[f].scalar;
        let from_bytes = |b: &[u8]| scalar.decode(b, true) as f32;
        layout
            .column(&body, &fields, f, n, |v| v as f32, from_bytes)
            .ok_or_else(short)
    };
    let (xs, ys, zs) = (coordinate(fx)?, coordinate(fy)?, coordinate(fz)?);
    let points = xs
        .iter()
        .zip(&ys)
        .zip(&zs)
        .map(|((&x, &y), &z)| Point::new(x, y, z))
        .collect();
    let colors = ["rgba", "rgb"]
        .iter()
        .find_map(|name| field_index(name))
        .map(|f| {
            let scalar = fields[f].scalar;
            layout
                .column(
                    &body,
                    &fields,
                    f,
                    n,
                    |v| text_bits(scalar, v),
                    |b| bits_of(scalar, b),
                )
                .ok_or_else(short)
        })
        .transpose()?;
    let scalars = (0..fields.len())
        .filter(|&f| {
            fields[f].count == 1
                && ![fx, fy, fz].contains(&f)
                && !matches!(fields[f].name.as_str(), "rgb" | "rgba" | "_")
        })
        .map(|f| Ok((fields[f].name.clone(), column(f)?)))
        .collect::<Result<_, ParseError>>()?;
    Ok(PcdData {
        points,
        width,
        height,
        colors,
        scalars,
    })
}

/// The point records as the file stores them.
enum Body {
    /// Every value of every point, in record order.
    Ascii(Vec<f64>),
    /// `DATA binary`: point after point, each a record of every field.
    Interleaved(Vec<u8>),
    /// `DATA binary_compressed`, decompressed: field after field, each all points' values.
    Columnar(Vec<u8>),
}

/// Where each field's first value lies, in each of the three bodies.
struct Layout {
    /// Index of the field's first value within an ascii record.
    value_offset: Vec<usize>,
    /// Byte offset within an interleaved record.
    byte_offset: Vec<usize>,
    /// Byte offset of the field's column in a columnar body.
    column_offset: Vec<usize>,
    values_per_point: usize,
    record: usize,
}

impl Layout {
    fn new(fields: &[Field], n: usize, record: usize) -> Self {
        let (mut v, mut b) = (0, 0);
        let (mut value_offset, mut byte_offset, mut column_offset) =
            (Vec::new(), Vec::new(), Vec::new());
        for f in fields {
            value_offset.push(v);
            byte_offset.push(b);
            // Used only for a columnar body, whose n × record was checked against its length.
            column_offset.push(n.saturating_mul(b));
            v += f.count;
            b += f.scalar.size() * f.count;
        }
        Self {
            value_offset,
            byte_offset,
            column_offset,
            values_per_point: v,
            record,
        }
    }

    /// Every point's (first) value of field `f`: from an ascii body's values by `from_value`,
    /// from a binary one's bytes by `from_bytes`, in one pass down the column (working out
    /// each value's place and body kind again was most of reading a large cloud). `None` for a
    /// binary body shorter than its header says (checked when it was read: never a panic).
    fn column<T>(
        &self,
        body: &Body,
        fields: &[Field],
        f: usize,
        n: usize,
        from_value: impl Fn(f64) -> T,
        from_bytes: impl Fn(&[u8]) -> T,
    ) -> Option<Vec<T>> {
        let size = fields[f].scalar.size();
        let (bytes, start, stride) = match body {
            Body::Ascii(v) => {
                let at = |i: usize| i * self.values_per_point + self.value_offset[f];
                return (0..n)
                    .map(|i| v.get(at(i)).map(|&x| from_value(x)))
                    .collect();
            }
            Body::Interleaved(b) => (b, self.byte_offset[f], self.record),
            Body::Columnar(b) => (b, self.column_offset[f], size * fields[f].count),
        };
        let needed = n.checked_sub(1).map_or(Some(0), |last| {
            last.checked_mul(stride)?
                .checked_add(start)?
                .checked_add(size)
        })?;
        if bytes.len() < needed || stride < size {
            return None;
        }
        Some(
            bytes[start.min(bytes.len())..]
                .chunks(stride)
                .take(n)
                .map(|c| from_bytes(&c[..size]))
                .collect(),
        )
    }
}

/// A packed colour read from ascii as its 32 bits: PCL stores `rgb` as a float whose bits are
/// 0x00RRGGBB (or as a U4), `rgba` likewise with alpha on top. In ascii PCL writes such a float
/// as its bits in decimal (an opaque colour's float is a NaN); a fractional value is a float's
/// text.
fn text_bits(scalar: Scalar, x: f64) -> u32 {
    let as_bits = x.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&x);
    if scalar == Scalar::F32 && !as_bits {
        (x as f32).to_bits()
    } else {
        x as u32
    }
}

/// A binary colour value's 32 bits: a 4-byte field's own, another type's value as a number.
fn bits_of(scalar: Scalar, b: &[u8]) -> u32 {
    match scalar {
        Scalar::F32 | Scalar::U32 | Scalar::I32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        other => other.decode(b, true) as u32,
    }
}

fn parse_ascii_body(
    r: &mut Reader,
    n: usize,
    values_per_point: usize,
) -> Result<Vec<f64>, ParseError> {
    let mut values =
        Vec::with_capacity(n.saturating_mul(values_per_point).min(r.remaining().len()));
    for i in 0..n {
        let line_no = r.line;
        let line = r.next_line()?.ok_or_else(|| {
            ParseError::line(line_no, format!("file ends after {i} of {n} points"))
        })?;
        let mut tokens = line.split_whitespace();
        for k in 0..values_per_point {
            let t = tokens.next().ok_or_else(|| {
                ParseError::line(
                    line_no,
                    format!("point {i} has {k} values, needs {values_per_point}"),
                )
            })?;
            values.push(parse_ascii_value(t).ok_or_else(|| {
                ParseError::line(line_no, format!("point {i}: {t:?} is not a number"))
            })?);
        }
    }
    Ok(values)
}

/// `DATA binary_compressed` as PCL writes it: a u32 compressed size, a u32 raw size, then the
/// LZF-compressed columns.
fn decompress_body(
    r: &mut Reader,
    n: usize,
    record: usize,
    data_line: usize,
) -> Result<Vec<u8>, ParseError> {
    let at = r.pos;
    let sizes = r.take(8, "the sizes of the compressed data")?;
    let compressed = u32::from_le_bytes([sizes[0], sizes[1], sizes[2], sizes[3]]) as usize;
    let raw = u32::from_le_bytes([sizes[4], sizes[5], sizes[6], sizes[7]]) as usize;
    let expected = record
        .checked_mul(n)
        .ok_or_else(|| ParseError::line(data_line, "data size overflows"))?;
    if raw != expected {
        return Err(ParseError::byte(
            at + 4,
            format!(
                "uncompressed size {raw} differs from {n} points × {record} bytes = {expected}"
            ),
        ));
    }
    // LZF expands at most 88:1 (a back reference of 264 bytes costs 3): a larger claim is a
    // corrupt header, not a reason to allocate gigabytes.
    if raw > compressed.saturating_mul(88).saturating_add(16) {
        return Err(ParseError::byte(
            at,
            format!("compressed size {compressed} cannot hold {raw} bytes"),
        ));
    }
    let data = r.take(compressed, "the compressed data")?;
    if raw == 0 {
        return Ok(Vec::new());
    }
    let mut out = vec![0u8; raw];
    match lzf_rust::decompress(data, &mut out) {
        Ok(written) if written == raw => Ok(out),
        Ok(written) => Err(ParseError::byte(
            at + 8,
            format!("compressed data holds {written} bytes, the header says {raw}"),
        )),
        Err(e) => Err(ParseError::byte(
            at + 8,
            format!("compressed data is corrupt: {e}"),
        )),
    }
}

fn parse_ascii_value(t: &str) -> Option<f64> {
    match t.to_ascii_lowercase().as_str() {
        "nan" | "-nan" => Some(f64::NAN),
        _ => t.parse::<f64>().ok(),
    }
}

/// Writes the points as an unorganised cloud (HEIGHT 1) with fields x y z (F4).
pub fn write_pcd(path: &Path, points: &[Point], encoding: PcdEncoding) -> Result<(), FileError> {
    write_bytes(path, &encode_pcd(points, encoding))
}

pub fn encode_pcd(points: &[Point], encoding: PcdEncoding) -> Vec<u8> {
    encode_pcd_fields(&PcdFields::points(points), encoding)
}

/// What [`encode_pcd_fields`] writes: x y z (F4), then `rgba` (U4) if given, then each named
/// U4 field (a `label`, say); every slice as long as `points`.
#[derive(Clone, Copy, Debug)]
pub struct PcdFields<'a> {
    pub points: &'a [Point],
    /// `width × height` must equal the number of points; height 1 for an unorganised cloud.
    pub width: usize,
    pub height: usize,
    pub colors: Option<&'a [u32]>,
    pub u32_fields: &'a [(&'a str, &'a [u32])],
}

impl<'a> PcdFields<'a> {
    pub fn points(points: &'a [Point]) -> Self {
        Self {
            points,
            width: points.len(),
            height: 1,
            colors: None,
            u32_fields: &[],
        }
    }
}

/// Writes points with colour and integer fields, organised or not.
pub fn write_pcd_fields(
    path: &Path,
    fields: &PcdFields,
    encoding: PcdEncoding,
) -> Result<(), FileError> {
    write_bytes(path, &encode_pcd_fields(fields, encoding))
}

/// # Panics
/// When a slice's length or `width × height` differs from the number of points: the caller
/// builds every column from the same cloud.
pub fn encode_pcd_fields(fields: &PcdFields, encoding: PcdEncoding) -> Vec<u8> {
    let n = fields.points.len();
    assert_eq!(
        fields.width * fields.height,
        n,
        "width × height must be the point count"
    );
    let mut u32_columns: Vec<(&str, &[u32])> = Vec::new();
    if let Some(c) = fields.colors {
        u32_columns.push(("rgba", c));
    }
    u32_columns.extend_from_slice(fields.u32_fields);
    assert!(
        u32_columns.iter().all(|(_, c)| c.len() == n),
        "a column's length is not the point count"
    );
    let names: String = u32_columns
        .iter()
        .map(|(name, _)| format!(" {name}"))
        .collect();
    let extra = u32_columns.len();
    let header = |enc: &str| {
        format!(
            "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z{names}\n\
             SIZE 4 4 4{}\nTYPE F F F{}\nCOUNT 1 1 1{}\nWIDTH {}\nHEIGHT {}\n\
             VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {enc}\n",
            " 4".repeat(extra),
            " U".repeat(extra),
            " 1".repeat(extra),
            fields.width,
            fields.height,
        )
    };
    match encoding {
        PcdEncoding::Ascii => {
            let mut out = header("ascii");
            out.reserve(n * (30 + 11 * extra));
            for (i, p) in fields.points.iter().enumerate() {
                // `{}` prints the shortest text that reads back to the same f32.
                let _ = write!(out, "{} {} {}", p.x, p.y, p.z);
                for (_, c) in &u32_columns {
                    let _ = write!(out, " {}", c[i]);
                }
                out.push('\n');
            }
            out.into_bytes()
        }
        PcdEncoding::Binary => {
            let mut out = header("binary").into_bytes();
            out.reserve(n * (12 + 4 * extra));
            for (i, p) in fields.points.iter().enumerate() {
                for v in [p.x, p.y, p.z] {
                    out.extend_from_slice(&v.to_le_bytes());
                }
                for (_, c) in &u32_columns {
                    out.extend_from_slice(&c[i].to_le_bytes());
                }
            }
            out
        }
        PcdEncoding::BinaryCompressed => {
            let mut raw = Vec::with_capacity(n * (12 + 4 * extra));
            for axis in 0..3 {
                for p in fields.points {
                    raw.extend_from_slice(&[p.x, p.y, p.z][axis].to_le_bytes());
                }
            }
            for (_, c) in &u32_columns {
                for v in c.iter() {
                    raw.extend_from_slice(&v.to_le_bytes());
                }
            }
            let mut packed = vec![0u8; lzf_rust::max_compressed_size(raw.len())];
            match lzf_rust::compress(&raw, &mut packed) {
                // The sizes are u32 in the format; larger data is written uncompressed.
                Ok(len) if len < raw.len() && raw.len() <= u32::MAX as usize => {
                    let mut out = header("binary_compressed").into_bytes();
                    out.extend_from_slice(&(len as u32).to_le_bytes());
                    out.extend_from_slice(&(raw.len() as u32).to_le_bytes());
                    out.extend_from_slice(&packed[..len]);
                    out
                }
                _ => encode_pcd_fields(fields, PcdEncoding::Binary),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<Point> {
        (0..500)
            .map(|i| {
                let t = i as f32 * 0.37;
                Point::new(t.sin() * 1.234567, t.cos() * -0.000123, t * 1e-3 + 0.75)
            })
            .collect()
    }

    #[test]
    fn round_trip_both_encodings() {
        let dir = tempfile::tempdir().unwrap();
        let pts = sample();
        for enc in [PcdEncoding::Ascii, PcdEncoding::Binary] {
            let path = dir.path().join(format!("{enc:?}.pcd"));
            write_pcd(&path, &pts, enc).unwrap();
            let back = read_pcd(&path).unwrap();
            assert_eq!(back.points, pts, "{enc:?}");
            assert_eq!((back.width, back.height), (pts.len(), 1));
        }
    }

    #[test]
    fn reads_pcl_layout_with_extra_fields_and_nan() {
        // As PCL writes PointXYZRGB, organised 2 × 1, one NaN point.
        let mut data = b"# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA binary\n".to_vec();
        for (x, y, z) in [(1.0f32, 2.0f32, 3.0f32), (f32::NAN, f32::NAN, f32::NAN)] {
            data.extend_from_slice(&x.to_le_bytes());
            data.extend_from_slice(&y.to_le_bytes());
            data.extend_from_slice(&z.to_le_bytes());
            data.extend_from_slice(&0xff00ffu32.to_le_bytes());
        }
        let d = parse_pcd(&data).unwrap();
        assert_eq!(d.points[0], Point::new(1.0, 2.0, 3.0));
        assert!(!d.points[1].is_finite());

        let ascii = b"VERSION .7\nFIELDS normal_x x y z\nSIZE 4 8 8 8\nTYPE F F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n0.5 1 2 nan\n";
        let d = parse_pcd(ascii).unwrap();
        assert_eq!((d.points[0].x, d.points[0].y), (1.0, 2.0));
        assert!(d.points[0].z.is_nan());
    }

    fn organised_with_fields() -> (Vec<Point>, Vec<u32>, Vec<u32>) {
        let pts: Vec<Point> = (0..12)
            .map(|i| {
                if i % 5 == 3 {
                    Point::new(f32::NAN, f32::NAN, f32::NAN)
                } else {
                    Point::new(i as f32 * 0.1, -(i as f32), 1.5 + i as f32 * 1e-3)
                }
            })
            .collect();
        let colors: Vec<u32> = (0..12).map(|i| 0xff00_0000 | (i * 0x010203)).collect();
        let labels: Vec<u32> = (0..12).map(|i| i % 4).collect();
        (pts, colors, labels)
    }

    fn same_points(a: &[Point], b: &[Point]) {
        assert_eq!(a.len(), b.len());
        for (p, q) in a.iter().zip(b) {
            assert!(p == q || (!p.is_finite() && !q.is_finite()), "{p:?} {q:?}");
        }
    }

    #[test]
    fn every_encoding_of_a_mixed_layout_reads_the_same() {
        // Padding, a leading field, a double x, a two-value field, colour as a float's bits,
        // 16- and 32-bit integers: each binary column is read in one pass, ascii value by value.
        // (name, size, type, count)
        type FieldSpec = (&'static str, usize, char, usize);
        let fields: [FieldSpec; 9] = [
            ("_", 1, 'U', 3),
            ("normal_x", 4, 'F', 1),
            ("x", 8, 'F', 1),
            ("y", 4, 'F', 1),
            ("z", 4, 'F', 1),
            ("rgb", 4, 'F', 1),
            ("intensity", 2, 'U', 1),
            ("curvature", 4, 'F', 2),
            ("label", 4, 'I', 1),
        ];
        let n = 7;
        // Each point's values, as f64, per field and count.
        let value = |i: usize, f: usize, k: usize| -> f64 {
            let t = i as f64;
            match fields[f].0 {
                "x" => 0.1 * t - 0.3,
                "y" if i == 3 => f64::NAN,
                "y" => -0.25 * t,
                "z" => 1.0 + 0.125 * t,
                "rgb" => f32::from_bits(0x00ff_0000 + i as u32 * 0x0101) as f64,
                "intensity" => (1000 * i) as f64,
                "label" => i as f64 - 3.0,
                _ => t + k as f64,
            }
        };
        let bytes_of = |f: usize, v: f64| -> Vec<u8> {
            match (fields[f].2, fields[f].1) {
                ('F', 8) => v.to_le_bytes().to_vec(),
                ('F', 4) => (v as f32).to_le_bytes().to_vec(),
                ('U', 2) => (v as u16).to_le_bytes().to_vec(),
                ('U', 1) => vec![v as u8],
                ('I', 4) => (v as i32).to_le_bytes().to_vec(),
                other => unreachable!("{other:?}"),
            }
        };
        let header = |data: &str| {
            let list = |g: &dyn Fn(&FieldSpec) -> String| {
                fields.iter().map(g).collect::<Vec<_>>().join(" ")
            };
            format!(
                "VERSION .7\nFIELDS {}\nSIZE {}\nTYPE {}\nCOUNT {}\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA {data}\n",
                list(&|f| f.0.to_string()),
                list(&|f| f.1.to_string()),
                list(&|f| f.2.to_string()),
                list(&|f| f.3.to_string()),
            )
        };
        let mut ascii = header("ascii");
        let mut interleaved = header("binary").into_bytes();
        for i in 0..n {
            let mut words = Vec::new();
            for (f, field) in fields.iter().enumerate() {
                for k in 0..field.3 {
                    let v = value(i, f, k);
                    interleaved.extend(bytes_of(f, v));
                    // PCL writes a packed colour in ascii as its bits.
                    words.push(if field.0 == "rgb" {
                        (v as f32).to_bits().to_string()
                    } else {
                        v.to_string()
                    });
                }
            }
            ascii += &(words.join(" ") + "\n");
        }
        let mut columns = Vec::new();
        for (f, field) in fields.iter().enumerate() {
            for i in 0..n {
                for k in 0..field.3 {
                    columns.extend(bytes_of(f, value(i, f, k)));
                }
            }
        }
        let mut packed = vec![0u8; lzf_rust::max_compressed_size(columns.len())];
        let len = lzf_rust::compress(&columns, &mut packed).unwrap();
        let mut compressed = header("binary_compressed").into_bytes();
        compressed.extend((len as u32).to_le_bytes());
        compressed.extend((columns.len() as u32).to_le_bytes());
        compressed.extend(&packed[..len]);

        let read: Vec<PcdData> = [ascii.into_bytes(), interleaved, compressed]
            .iter()
            .map(|d| parse_pcd(d).unwrap())
            .collect();
        for d in &read {
            for (i, p) in d.points.iter().enumerate() {
                let want = Point::new(
                    value(i, 2, 0) as f32,
                    value(i, 3, 0) as f32,
                    value(i, 4, 0) as f32,
                );
                assert!(p == &want || (i == 3 && p.y.is_nan()), "{i}: {p:?}");
            }
            let colours: Vec<u32> = (0..n).map(|i| 0x00ff_0000 + i as u32 * 0x0101).collect();
            assert_eq!(d.colors.as_deref(), Some(&colours[..]));
            for (name, f) in [("normal_x", 1), ("intensity", 6), ("label", 8)] {
                let want: Vec<f64> = (0..n).map(|i| value(i, f, 0)).collect();
                assert_eq!(d.scalar(name), Some(&want[..]), "{name}");
            }
            // A two-value field is no scalar, and padding is never one.
            assert!(d.scalar("curvature").is_none() && d.scalar("_").is_none());
        }
    }

    #[test]
    fn organised_clouds_with_colour_and_labels_round_trip_in_every_encoding() {
        let (pts, colors, labels) = organised_with_fields();
        let fields = PcdFields {
            points: &pts,
            width: 4,
            height: 3,
            colors: Some(&colors),
            u32_fields: &[("label", &labels)],
        };
        for enc in [
            PcdEncoding::Ascii,
            PcdEncoding::Binary,
            PcdEncoding::BinaryCompressed,
        ] {
            let bytes = encode_pcd_fields(&fields, enc);
            let d = parse_pcd(&bytes).unwrap();
            assert_eq!((d.width, d.height), (4, 3), "{enc:?}");
            assert!(d.is_organised());
            same_points(&d.points, &pts);
            assert_eq!(d.colors.as_deref(), Some(colors.as_slice()), "{enc:?}");
            let back: Vec<u32> = d
                .scalar("label")
                .unwrap()
                .iter()
                .map(|&v| v as u32)
                .collect();
            assert_eq!(back, labels, "{enc:?}");
        }
        // Noise does not compress: written as binary, which PCL reads too.
        let mut state = 0x9e37_79b9u32;
        let noise: Vec<Point> = (0..50)
            .map(|_| {
                let mut next = || {
                    state ^= state << 13;
                    state ^= state >> 17;
                    state ^= state << 5;
                    f32::from_bits(0x3f80_0000 | (state >> 9))
                };
                Point::new(next(), next(), next())
            })
            .collect();
        let raw = encode_pcd(&noise, PcdEncoding::BinaryCompressed);
        assert!(String::from_utf8_lossy(&raw).contains("DATA binary\n"));
        assert_eq!(parse_pcd(&raw).unwrap().points, noise);
        // A large repetitive cloud does.
        let big: Vec<Point> = (0..20_000)
            .map(|i| Point::new((i % 7) as f32, 0.0, 1.0))
            .collect();
        let packed = encode_pcd(&big, PcdEncoding::BinaryCompressed);
        assert!(String::from_utf8_lossy(&packed[..300]).contains("DATA binary_compressed"));
        assert!(packed.len() < big.len() * 12 / 4, "{}", packed.len());
        assert_eq!(parse_pcd(&packed).unwrap().points, big);
    }

    #[test]
    fn reads_a_real_kinect_frame() {
        // OSD learn20 (data/osd/README.md): PCL's binary_compressed, label x y z rgba.
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/osd/learn20.pcd");
        let d = read_pcd(&path).unwrap();
        assert_eq!((d.width, d.height, d.points.len()), (640, 480, 307_200));
        let finite: Vec<&Point> = d.points.iter().filter(|p| p.is_finite()).collect();
        assert!(finite.len() > 100_000, "{}", finite.len());
        // Metres, in front of the camera (z forward), within a Kinect's range.
        assert!(finite.iter().all(|p| p.z > 0.3 && p.z < 5.0));
        let labels = d.scalar("label").unwrap();
        // NaN points carry label 0; the table 1–9; objects 10·k + j.
        for (p, &l) in d.points.iter().zip(labels) {
            if !p.z.is_finite() {
                assert_eq!(l, 0.0);
            }
        }
        assert!(labels.iter().any(|&l| (1.0..10.0).contains(&l)));
        assert!(labels.iter().any(|&l| l >= 20.0));
        // Colour kept: not all one value.
        let colors = d.colors.as_ref().unwrap();
        assert!(colors.iter().any(|&c| c & 0xffffff != colors[0] & 0xffffff));
        // Written back compressed and read again: the same cloud.
        let labels_u32: Vec<u32> = labels.iter().map(|&l| l as u32).collect();
        let again = parse_pcd(&encode_pcd_fields(
            &PcdFields {
                points: &d.points,
                width: d.width,
                height: d.height,
                colors: Some(colors),
                u32_fields: &[("label", &labels_u32)],
            },
            PcdEncoding::BinaryCompressed,
        ))
        .unwrap();
        same_points(&again.points, &d.points);
        assert_eq!(again.colors.as_ref(), Some(colors));
    }

    #[test]
    fn found_in_review_an_empty_cloud_with_a_huge_count_and_pcl_ascii_colour() {
        // WIDTH 0 bounds no COUNT by the data: the bytes per point overflowed.
        for enc in ["ascii", "binary", "binary_compressed"] {
            let text = format!(
                "FIELDS x y z\nSIZE 8 4 4\nTYPE F F F\nCOUNT 3000000000000000000 1 1\nWIDTH 0\nPOINTS 0\nDATA {enc}\n"
            );
            let e = parse_pcd(text.as_bytes()).unwrap_err();
            assert!(e.what.contains("overflow"), "{enc}: {e}");
        }
        // PCL's ascii writer prints a float rgb as its bits in decimal (0xFF0000FF here).
        let d = parse_pcd(b"FIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nWIDTH 2\nDATA ascii\n0 0 1 4278190335\n0 0 1 2.5\n").unwrap();
        assert_eq!(
            d.colors.as_deref(),
            Some(&[0xFF00_00FFu32, 2.5f32.to_bits()][..])
        );
        // More points than the reader takes.
        let e = parse_pcd(
            b"FIELDS x y z\nSIZE 1 1 1\nTYPE U U U\nWIDTH 1431655765\nDATA binary_compressed\n\x00\x00\x00\x00\x00\x00\x00\x00",
        )
        .unwrap_err();
        assert!(e.what.contains("more than"), "{e}");
    }

    #[test]
    fn hand_made_lzf_streams_decode_as_liblzf_defines_them() {
        // Not our encoder's output: a literal run (control byte n < 32: n + 1 bytes follow) and
        // a back reference (control 0b111_ooooo, an extra length byte, the offset's low byte:
        // copy 7 + extra + 2 bytes from offset + 1 back), the two token kinds of liblzf.
        let xs = [0.1f32, 0.2, 0.3, 0.1, 0.2, 0.3];
        let mut raw = Vec::new();
        for v in xs {
            raw.extend_from_slice(&v.to_le_bytes());
        }
        for v in [1.0f32; 6].iter().chain(&[0.5, 0.6, 0.7, 0.5, 0.6, 0.7]) {
            raw.extend_from_slice(&v.to_le_bytes());
        }
        // x's second half repeats its first: 12 literal bytes, then 12 copied from 12 back.
        let mut stream = vec![11u8];
        stream.extend_from_slice(&raw[..12]);
        stream.extend_from_slice(&[0xE0, 3, 11]);
        for chunk in raw[24..].chunks(32) {
            stream.push(chunk.len() as u8 - 1);
            stream.extend_from_slice(chunk);
        }
        let mut file = b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 6\nHEIGHT 1\nPOINTS 6\nDATA binary_compressed\n".to_vec();
        file.extend_from_slice(&(stream.len() as u32).to_le_bytes());
        file.extend_from_slice(&(raw.len() as u32).to_le_bytes());
        file.extend_from_slice(&stream);
        let d = parse_pcd(&file).unwrap();
        let zs = [0.5f32, 0.6, 0.7, 0.5, 0.6, 0.7];
        for (i, p) in d.points.iter().enumerate() {
            assert_eq!(*p, Point::new(xs[i], 1.0, zs[i]), "point {i}");
        }
    }

    #[test]
    fn corrupt_compressed_data_is_an_error_not_a_panic() {
        let big: Vec<Point> = (0..5_000)
            .map(|i| Point::new((i % 7) as f32, 0.0, 1.0))
            .collect();
        let packed = encode_pcd(&big, PcdEncoding::BinaryCompressed);
        let body = packed
            .windows(18)
            .position(|w| w == b"binary_compressed\n")
            .unwrap()
            + 18;
        // Cut short, a raw size that lies, and flipped bytes inside the stream.
        assert!(parse_pcd(&packed[..packed.len() - 10]).is_err());
        let mut lie = packed.clone();
        lie[body + 4..body + 8].copy_from_slice(&1_000u32.to_le_bytes());
        assert!(parse_pcd(&lie)
            .unwrap_err()
            .what
            .contains("uncompressed size"));
        let mut huge = packed.clone();
        huge[body..body + 4].copy_from_slice(&1u32.to_le_bytes());
        assert!(parse_pcd(&huge).is_err());
        for k in 0..40 {
            let mut flipped = packed.clone();
            let at = body + 8 + k * 7 % (packed.len() - body - 8);
            flipped[at] ^= 0xa5;
            let _ = parse_pcd(&flipped);
        }
    }

    #[test]
    fn bad_files_say_where() {
        let truncated = &encode_pcd(&sample(), PcdEncoding::Binary)[..300];
        let e = parse_pcd(truncated).unwrap_err();
        assert!(e.at.starts_with("byte "), "{e}");
        assert!(e.what.contains("ends inside"), "{e}");

        let e =
            parse_pcd(b"FIELDS x y\nSIZE 4 4\nTYPE F F\nWIDTH 1\nDATA ascii\n1 2\n").unwrap_err();
        assert!(e.what.contains("x, y and z"), "{e}");

        let e = parse_pcd(
            b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nDATA ascii\n1 2 3\n1 2 oops\n",
        )
        .unwrap_err();
        assert_eq!(e.at, "line 7");
        assert!(e.what.contains("oops"));

        let e =
            parse_pcd(b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA binary_compressed\n")
                .unwrap_err();
        assert!(e.what.contains("data"), "{e}");

        // Found by the pcd fuzz target: a COUNT of 5·10¹⁴ asked for a buffer of that many
        // values (and a larger one overflowed the sum).
        for count in ["500002671686718", "18446744073709551615"] {
            let text = format!(
                "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 {count}\nWIDTH 3\nDATA ascii\n0 1 2\n"
            );
            let e = parse_pcd(text.as_bytes()).unwrap_err();
            assert!(e.what.contains("COUNT"), "{e}");
        }
        let empty = parse_pcd(
            b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 99999999999\nWIDTH 0\nDATA ascii\n",
        );
        assert!(empty.is_ok_and(|d| d.points.is_empty()));

        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.pcd");
        std::fs::write(&path, b"FIELDS x y z\n").unwrap();
        let msg = read_pcd(&path).unwrap_err().to_string();
        assert!(msg.contains("bad.pcd") && msg.contains("DATA"), "{msg}");
    }
}
