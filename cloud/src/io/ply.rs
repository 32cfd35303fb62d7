//! PLY files: vertices and (triangulated) faces, ascii or binary of either endianness.

use std::fmt::Write as _;
use std::path::Path;

use super::bytes::{Reader, Scalar};
use super::{read_bytes, write_bytes, FileError, ParseError};
use crate::Point;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyEncoding {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

/// The vertices and the faces (polygons fanned into triangles) of a PLY file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlyData {
    pub vertices: Vec<Point>,
    pub faces: Vec<[u32; 3]>,
}

enum Property {
    Scalar {
        name: String,
        ty: Scalar,
    },
    List {
        name: String,
        count: Scalar,
        item: Scalar,
    },
}

struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

fn scalar_type(name: &str) -> Option<Scalar> {
    Some(match name {
        "char" | "int8" => Scalar::I8,
        "uchar" | "uint8" => Scalar::U8,
        "short" | "int16" => Scalar::I16,
        "ushort" | "uint16" => Scalar::U16,
        "int" | "int32" => Scalar::I32,
        "uint" | "uint32" => Scalar::U32,
        "float" | "float32" => Scalar::F32,
        "double" | "float64" => Scalar::F64,
        _ => return None,
    })
}

pub fn read_ply(path: &Path) -> Result<PlyData, FileError> {
    let bytes = read_bytes(path)?;
    parse_ply(&bytes).map_err(|e| FileError::parse(path, e))
}

/// Parses a whole PLY file held in memory.
pub fn parse_ply(data: &[u8]) -> Result<PlyData, ParseError> {
    let mut r = Reader::new(data);
    if r.next_line()?.map(str::trim) != Some("ply") {
        return Err(ParseError::line(
            1,
            "not a PLY file: the first line must be \"ply\"",
        ));
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let line_no = r.line;
        let line = r
            .next_line()?
            .ok_or_else(|| ParseError::line(line_no, "header ends without end_header"))?;
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [] => {}
            ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, _version] => {
                encoding = Some(match *f {
                    "ascii" => PlyEncoding::Ascii,
                    "binary_little_endian" => PlyEncoding::BinaryLittleEndian,
                    "binary_big_endian" => PlyEncoding::BinaryBigEndian,
                    other => {
                        return Err(ParseError::line(
                            line_no,
                            format!("unknown format {other:?}"),
                        ))
                    }
                })
            }
            ["element", name, count] => {
                let count = count.parse::<usize>().map_err(|_| {
                    ParseError::line(line_no, format!("element {name}: bad count {count:?}"))
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            ["property", "list", count, item, name] => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| ParseError::line(line_no, "property before any element"))?;
                let (Some(count), Some(item)) = (scalar_type(count), scalar_type(item)) else {
                    return Err(ParseError::line(
                        line_no,
                        format!("list property {name}: unknown type"),
                    ));
                };
                if matches!(count, Scalar::F32 | Scalar::F64) {
                    return Err(ParseError::line(
                        line_no,
                        format!("list property {name}: count type must be an integer"),
                    ));
                }
                el.properties.push(Property::List {
                    name: name.to_string(),
                    count,
                    item,
                });
            }
            ["property", ty, name] => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| ParseError::line(line_no, "property before any element"))?;
                let ty = scalar_type(ty).ok_or_else(|| {
                    ParseError::line(line_no, format!("property {name}: unknown type {ty:?}"))
                })?;
                el.properties.push(Property::Scalar {
                    name: name.to_string(),
                    ty,
                });
            }
            ["end_header"] => break,
            _ => {
                return Err(ParseError::line(
                    line_no,
                    format!("unrecognised header line {line:?}"),
                ))
            }
        }
    }
    let encoding =
        encoding.ok_or_else(|| ParseError::line(r.line - 1, "header has no format line"))?;
    let mut out = PlyData::default();
    let mut ascii_tokens: Vec<String> = Vec::new();
    for el in &elements {
        let is_vertex = el.name == "vertex";
        let is_face = el.name == "face";
        let mut xyz = [usize::MAX; 3];
        if is_vertex {
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                xyz[k] = el
                    .properties
                    .iter()
                    .position(|p| matches!(p, Property::Scalar { name, .. } if name == axis))
                    .ok_or_else(|| {
                        ParseError::line(1, format!("element vertex has no scalar property {axis}"))
                    })?;
            }
            out.vertices.reserve(el.count.min(data.len() / 3));
        }
        // A binary record of no properties takes no bytes: there is nothing to read, however
        // large its count (a loop over it would never end; found by the ply fuzz target).
        if el.properties.is_empty() && encoding != PlyEncoding::Ascii {
            continue;
        }
        let mut scalars = vec![0.0f64; el.properties.len()];
        let mut list: Vec<f64> = Vec::new();
        for i in 0..el.count {
            let start = r.pos;
            let start_line = r.line;
            // Ascii records are one line each; binary ones are read property by property.
            let mut tokens = if encoding == PlyEncoding::Ascii {
                let line = r.next_line()?.ok_or_else(|| {
                    ParseError::line(
                        start_line,
                        format!("file ends after {i} of {} {} records", el.count, el.name),
                    )
                })?;
                ascii_tokens.clear();
                ascii_tokens.extend(line.split_whitespace().map(str::to_string));
                Some(ascii_tokens.iter())
            } else {
                None
            };
            let little = encoding == PlyEncoding::BinaryLittleEndian;
            let what = format!("{} {i}", el.name);
            let mut value = |ty: Scalar, r: &mut Reader| -> Result<f64, ParseError> {
                match tokens.as_mut() {
                    Some(t) => {
                        let tok = t.next().ok_or_else(|| {
                            ParseError::line(
                                start_line,
                                format!("{what}: too few values on the line"),
                            )
                        })?;
                        tok.parse::<f64>().map_err(|_| {
                            ParseError::line(start_line, format!("{what}: {tok:?} is not a number"))
                        })
                    }
                    None => r.scalar(ty, little, &what),
                }
            };
            for (k, p) in el.properties.iter().enumerate() {
                match p {
                    Property::Scalar { ty, .. } => scalars[k] = value(*ty, &mut r)?,
                    Property::List { name, count, item } => {
                        let raw = value(*count, &mut r)?;
                        let n = Scalar::as_index(raw).ok_or_else(|| {
                            ParseError::byte(
                                start,
                                format!("{} {i}: list {name} has a bad length {raw}", el.name),
                            )
                        })?;
                        list.clear();
                        for _ in 0..n {
                            list.push(value(*item, &mut r)?);
                        }
                        if is_face && (name == "vertex_indices" || name == "vertex_index") {
                            push_fan(&list, out.vertices.len(), &mut out.faces).map_err(
                                |what| at(encoding, start, start_line, format!("face {i}: {what}")),
                            )?;
                        }
                    }
                }
            }
            if is_vertex {
                out.vertices.push(Point::new(
                    scalars[xyz[0]] as f32,
                    scalars[xyz[1]] as f32,
                    scalars[xyz[2]] as f32,
                ));
            }
        }
    }
    Ok(out)
}

fn at(encoding: PlyEncoding, byte: usize, line: usize, what: String) -> ParseError {
    match encoding {
        PlyEncoding::Ascii => ParseError::line(line, what),
        _ => ParseError::byte(byte, what),
    }
}

/// Fans a polygon (v0, v1, …, vk) into triangles (v0, vi, vi+1).
fn push_fan(indices: &[f64], vertex_count: usize, faces: &mut Vec<[u32; 3]>) -> Result<(), String> {
    if indices.len() < 3 {
        return Err(format!(
            "a face needs at least 3 vertices, has {}",
            indices.len()
        ));
    }
    let mut idx = Vec::with_capacity(indices.len());
    for &v in indices {
        match Scalar::as_index(v) {
            Some(i) if i < vertex_count => idx.push(i as u32),
            _ => {
                return Err(format!(
                    "vertex index {v} is not one of the {vertex_count} vertices"
                ))
            }
        }
    }
    for k in 1..idx.len() - 1 {
        faces.push([idx[0], idx[k], idx[k + 1]]);
    }
    Ok(())
}

/// Writes vertices (float x y z) and, if any, triangles (uchar count, int indices).
pub fn write_ply(path: &Path, data: &PlyData, encoding: PlyEncoding) -> Result<(), FileError> {
    write_bytes(path, &encode_ply(data, encoding))
}

pub fn encode_ply(data: &PlyData, encoding: PlyEncoding) -> Vec<u8> {
    let format = match encoding {
        PlyEncoding::Ascii => "ascii",
        PlyEncoding::BinaryLittleEndian => "binary_little_endian",
        PlyEncoding::BinaryBigEndian => "binary_big_endian",
    };
    let mut header = format!(
        "ply\nformat {format} 1.0\ncomment written by vantage\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\n",
        data.vertices.len()
    );
    if !data.faces.is_empty() {
        let _ = write!(
            header,
            "element face {}\nproperty list uchar int vertex_indices\n",
            data.faces.len()
        );
    }
    header.push_str("end_header\n");
    let mut out = header.into_bytes();
    match encoding {
        PlyEncoding::Ascii => {
            let mut body = String::new();
            for p in &data.vertices {
                let _ = writeln!(body, "{} {} {}", p.x, p.y, p.z);
            }
            for f in &data.faces {
                let _ = writeln!(body, "3 {} {} {}", f[0], f[1], f[2]);
            }
            out.extend_from_slice(body.as_bytes());
        }
        PlyEncoding::BinaryLittleEndian | PlyEncoding::BinaryBigEndian => {
            let le = encoding == PlyEncoding::BinaryLittleEndian;
            let f32b = |v: f32| if le { v.to_le_bytes() } else { v.to_be_bytes() };
            let i32b = |v: i32| if le { v.to_le_bytes() } else { v.to_be_bytes() };
            for p in &data.vertices {
                for v in [p.x, p.y, p.z] {
                    out.extend_from_slice(&f32b(v));
                }
            }
            for f in &data.faces {
                out.push(3);
                for &i in f {
                    out.extend_from_slice(&i32b(i as i32));
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> PlyData {
        PlyData {
            vertices: vec![
                Point::new(0.0, 0.0, 0.0),
                Point::new(0.1, 0.0, 0.0),
                Point::new(0.0, 0.1, 0.0),
                Point::new(0.0, 0.0, 0.123_456_79),
            ],
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn round_trip_every_encoding() {
        let dir = tempfile::tempdir().unwrap();
        for enc in [
            PlyEncoding::Ascii,
            PlyEncoding::BinaryLittleEndian,
            PlyEncoding::BinaryBigEndian,
        ] {
            let path = dir.path().join(format!("{enc:?}.ply"));
            write_ply(&path, &tetra(), enc).unwrap();
            assert_eq!(read_ply(&path).unwrap(), tetra(), "{enc:?}");
        }
        let cloud_only = PlyData {
            vertices: tetra().vertices,
            faces: vec![],
        };
        assert_eq!(
            parse_ply(&encode_ply(&cloud_only, PlyEncoding::Ascii)).unwrap(),
            cloud_only
        );
    }

    #[test]
    fn quads_are_fanned_and_extra_properties_skipped() {
        let text = b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\nproperty int flags\nend_header\n0 0 0 255\n1 0 0 255\n1 1 0 255\n0 1 0 255\n4 0 1 2 3 7\n";
        let d = parse_ply(text).unwrap();
        assert_eq!(d.faces, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn a_binary_element_of_no_properties_is_read_at_once_whatever_its_count() {
        // Found by the ply fuzz target: 2⁶⁴ − 1 records of zero bytes each never ended.
        let text = b"ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nelement junk 18446744073709551615\nend_header\n";
        // (Before the fix this test never returned.)
        let d = parse_ply(text).unwrap();
        assert!(d.vertices.is_empty());
    }

    #[test]
    fn bad_files_say_where() {
        let bin = encode_ply(&tetra(), PlyEncoding::BinaryLittleEndian);
        let e = parse_ply(&bin[..bin.len() - 5]).unwrap_err();
        assert!(
            e.at.starts_with("byte ") && e.what.contains("face 3"),
            "{e}"
        );
        let e = parse_ply(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n3 0 1 5\n").unwrap_err();
        assert!(e.what.contains("vertex index 1"), "{e}");
        assert_eq!(e.at, "line 11");
        let e = parse_ply(b"solid x\n").unwrap_err();
        assert!(e.what.contains("not a PLY"));
        let e = parse_ply(
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n",
        )
        .unwrap_err();
        assert!(e.what.contains("property y"), "{e}");
    }
}
