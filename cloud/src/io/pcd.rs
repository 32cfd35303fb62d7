//! PCD files as PCL writes them: header v0.7 (v0.6 accepted), `DATA ascii` or `DATA binary`.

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
}

/// What a PCD file holds that the project uses: the points (NaN kept, as in organised clouds)
/// and the organisation.
#[derive(Clone, Debug, PartialEq)]
pub struct PcdData {
    pub points: Vec<Point>,
    pub width: usize,
    pub height: usize,
}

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
                encoding =
                    match values.first().copied() {
                        Some("ascii") => PcdEncoding::Ascii,
                        Some("binary") => PcdEncoding::Binary,
                        Some("binary_compressed") => return Err(ParseError::line(
                            line_no,
                            "DATA binary_compressed is not supported; re-save as ascii or binary",
                        )),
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
    // Offset (in values) of x, y and z within a record.
    let mut xyz = [usize::MAX; 3];
    let mut offset = 0;
    for f in &fields {
        if let Some(k) = ["x", "y", "z"].iter().position(|n| *n == f.name) {
            xyz[k] = offset;
        }
        offset = offset
            .checked_add(f.count)
            .ok_or_else(|| ParseError::line(data_line, "COUNT: the values per point overflow"))?;
    }
    let values_per_point = offset;
    if xyz.contains(&usize::MAX) {
        return Err(ParseError::line(
            data_line,
            "FIELDS must include x, y and z",
        ));
    }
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
    let mut values = vec![0.0f64; if n == 0 { 0 } else { values_per_point }];
    let mut points = Vec::with_capacity(n.min(r.remaining().len()));
    match encoding {
        PcdEncoding::Ascii => {
            for i in 0..n {
                let line_no = r.line;
                let line = r.next_line()?.ok_or_else(|| {
                    ParseError::line(line_no, format!("file ends after {i} of {n} points"))
                })?;
                let mut tokens = line.split_whitespace();
                for (k, v) in values.iter_mut().enumerate() {
                    let t = tokens.next().ok_or_else(|| {
                        ParseError::line(
                            line_no,
                            format!("point {i} has {k} values, needs {values_per_point}"),
                        )
                    })?;
                    *v = parse_ascii_value(t).ok_or_else(|| {
                        ParseError::line(line_no, format!("point {i}: {t:?} is not a number"))
                    })?;
                }
                points.push(Point::new(
                    values[xyz[0]] as f32,
                    values[xyz[1]] as f32,
                    values[xyz[2]] as f32,
                ));
            }
        }
        PcdEncoding::Binary => {
            let record: usize = fields.iter().map(|f| f.scalar.size() * f.count).sum();
            let needed = record
                .checked_mul(n)
                .ok_or_else(|| ParseError::line(data_line, "data size overflows"))?;
            let start = r.pos;
            let body = r.take(
                needed,
                &format!("binary data of {n} points × {record} bytes"),
            )?;
            for i in 0..n {
                let mut at = i * record;
                let mut k = 0;
                for f in &fields {
                    for _ in 0..f.count {
                        values[k] = f.scalar.decode(&body[at..at + f.scalar.size()], true);
                        at += f.scalar.size();
                        k += 1;
                    }
                }
                points.push(Point::new(
                    values[xyz[0]] as f32,
                    values[xyz[1]] as f32,
                    values[xyz[2]] as f32,
                ));
            }
            debug_assert_eq!(r.pos, start + needed);
        }
    }
    Ok(PcdData {
        points,
        width,
        height,
    })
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
    let mut header = String::new();
    let n = points.len();
    let enc = match encoding {
        PcdEncoding::Ascii => "ascii",
        PcdEncoding::Binary => "binary",
    };
    let _ = write!(
        header,
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n\
         COUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {enc}\n"
    );
    let mut out = header.into_bytes();
    match encoding {
        PcdEncoding::Ascii => {
            let mut body = String::with_capacity(n * 30);
            for p in points {
                // `{}` prints the shortest text that reads back to the same f32.
                let _ = writeln!(body, "{} {} {}", p.x, p.y, p.z);
            }
            out.extend_from_slice(body.as_bytes());
        }
        PcdEncoding::Binary => {
            out.reserve(n * 12);
            for p in points {
                for v in [p.x, p.y, p.z] {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
    }
    out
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
        assert!(e.what.contains("binary_compressed"));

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
