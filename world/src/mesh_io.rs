//! Mesh files: OBJ, STL (ascii and binary) and PLY, read into a [`Mesh`] with located errors.
//!
//! OBJ and STL are parsed here rather than with a crate so that a bad file names the line or
//! byte that is wrong, and so that the fuzzers reach every branch without a panic.

use std::path::Path;

use cloud::io::{parse_ply, FileError, ParseError};
use nalgebra::Point3;

use crate::mesh::Mesh;

/// Reads a mesh, choosing the format by the extension (obj, stl, ply; any case).
pub fn read_mesh(path: &Path) -> Result<Mesh, FileError> {
    let bytes = cloud::io::read_bytes(path)?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let parsed = match ext.as_str() {
        "obj" => parse_obj(&bytes),
        "stl" => parse_stl(&bytes),
        "ply" => parse_ply(&bytes).map(|d| Mesh {
            vertices: d.vertices.iter().map(|p| p.to_point3()).collect(),
            triangles: d.faces,
        }),
        other => Err(ParseError {
            at: "file name".into(),
            what: format!("unknown mesh format {other:?}: use .obj, .stl or .ply"),
        }),
    };
    let mesh = parsed.map_err(|e| FileError::parse(path, e))?;
    check_mesh(&mesh).map_err(|e| FileError::parse(path, e))?;
    Ok(mesh)
}

/// A mesh the rest of the system can use: some triangles, finite vertices, indices in range.
pub fn check_mesh(mesh: &Mesh) -> Result<(), ParseError> {
    let whole = |what: String| ParseError {
        at: "mesh".into(),
        what,
    };
    if mesh.triangles.is_empty() {
        return Err(whole("the mesh has no triangles".into()));
    }
    if let Some(i) = mesh
        .vertices
        .iter()
        .position(|v| !v.coords.iter().all(|c| c.is_finite()))
    {
        return Err(whole(format!("vertex {i} is not finite")));
    }
    let n = mesh.vertices.len() as u32;
    if let Some(t) = mesh
        .triangles
        .iter()
        .position(|t| t.iter().any(|&i| i >= n))
    {
        return Err(whole(format!(
            "triangle {t} refers to a vertex beyond the {n} there are"
        )));
    }
    Ok(())
}

/// The three coordinates of a text vertex record (OBJ `v`, STL `vertex`).
fn vertex_coordinates<'a>(
    words: &mut impl Iterator<Item = &'a str>,
    line_no: usize,
) -> Result<[f32; 3], ParseError> {
    let mut c = [0.0f32; 3];
    for (k, slot) in c.iter_mut().enumerate() {
        let w = words.next().ok_or_else(|| {
            ParseError::line(line_no, format!("vertex has {k} coordinates, needs 3"))
        })?;
        *slot = w.parse().map_err(|_| {
            ParseError::line(line_no, format!("vertex coordinate {w:?} is not a number"))
        })?;
    }
    Ok(c)
}

/// Wavefront OBJ: `v` and `f` records (v, v/vt, v//vn, v/vt/vn; negative indices count back);
/// polygons are fanned into triangles; everything else is ignored.
pub fn parse_obj(data: &[u8]) -> Result<Mesh, ParseError> {
    let text = std::str::from_utf8(data)
        .map_err(|e| ParseError::byte(e.valid_up_to(), "OBJ file is not valid UTF-8 text"))?;
    let mut mesh = Mesh::default();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let c = vertex_coordinates(&mut words, line_no)?;
                mesh.vertices.push(Point3::new(c[0], c[1], c[2]));
            }
            Some("f") => {
                let mut idx = Vec::new();
                for w in words {
                    let first = w.split('/').next().unwrap_or("");
                    let v: i64 = first.parse().map_err(|_| {
                        ParseError::line(line_no, format!("face index {w:?} is not an integer"))
                    })?;
                    let n = mesh.vertices.len() as i64;
                    let resolved = if v > 0 { v - 1 } else { n + v };
                    if v == 0 || resolved < 0 || resolved >= n {
                        return Err(ParseError::line(
                            line_no,
                            format!("face index {v} does not name one of the {n} vertices defined so far"),
                        ));
                    }
                    idx.push(resolved as u32);
                }
                if idx.len() < 3 {
                    return Err(ParseError::line(
                        line_no,
                        format!("face has {} vertices, needs 3", idx.len()),
                    ));
                }
                for k in 1..idx.len() - 1 {
                    mesh.triangles.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(mesh)
}

/// STL, ascii (`solid …`) or binary (80-byte header, count, 50 bytes per triangle).
pub fn parse_stl(data: &[u8]) -> Result<Mesh, ParseError> {
    // Binary files may also start with "solid"; the size decides.
    let binary_size = |n: usize| 84 + 50 * n;
    let looks_binary = data.len() >= 84 && {
        let n = u32::from_le_bytes([data[80], data[81], data[82], data[83]]) as usize;
        binary_size(n) == data.len()
    };
    // Text never holds NUL bytes; a binary header padded with zeros does.
    let has_nul = data.iter().take(1024).any(|&b| b == 0);
    if looks_binary || has_nul || !data.starts_with(b"solid") {
        parse_binary_stl(data)
    } else {
        parse_ascii_stl(data)
    }
}

fn parse_binary_stl(data: &[u8]) -> Result<Mesh, ParseError> {
    if data.len() < 84 {
        return Err(ParseError::byte(
            data.len(),
            "binary STL ends inside its 84-byte header",
        ));
    }
    let n = u32::from_le_bytes([data[80], data[81], data[82], data[83]]) as usize;
    let needed = 84usize.saturating_add(n.saturating_mul(50));
    if data.len() < needed {
        let whole = (data.len() - 84) / 50;
        return Err(ParseError::byte(
            84 + whole * 50,
            format!("binary STL declares {n} triangles but ends after {whole}"),
        ));
    }
    let mut mesh = Mesh::default();
    for t in 0..n {
        let rec = &data[84 + t * 50..84 + t * 50 + 50];
        let base = mesh.vertices.len() as u32;
        for v in 0..3 {
            let at = 12 + v * 12;
            let f = |k: usize| {
                f32::from_le_bytes([
                    rec[at + k],
                    rec[at + k + 1],
                    rec[at + k + 2],
                    rec[at + k + 3],
                ])
            };
            mesh.vertices.push(Point3::new(f(0), f(4), f(8)));
        }
        mesh.triangles.push([base, base + 1, base + 2]);
    }
    Ok(mesh)
}

fn parse_ascii_stl(data: &[u8]) -> Result<Mesh, ParseError> {
    let text = std::str::from_utf8(data)
        .map_err(|e| ParseError::byte(e.valid_up_to(), "ascii STL is not valid UTF-8 text"))?;
    let mut mesh = Mesh::default();
    let mut pending: Vec<u32> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let mut words = line.split_whitespace();
        match words.next() {
            Some("vertex") => {
                let c = vertex_coordinates(&mut words, line_no)?;
                pending.push(mesh.vertices.len() as u32);
                mesh.vertices.push(Point3::new(c[0], c[1], c[2]));
            }
            Some("endloop") => {
                if pending.len() < 3 {
                    return Err(ParseError::line(
                        line_no,
                        format!("facet has {} vertices, needs 3", pending.len()),
                    ));
                }
                for k in 1..pending.len() - 1 {
                    mesh.triangles
                        .push([pending[0], pending[k], pending[k + 1]]);
                }
                pending.clear();
            }
            _ => {}
        }
    }
    if !pending.is_empty() {
        return Err(ParseError::line(
            text.lines().count(),
            "file ends inside a facet (no endloop)",
        ));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    const CUBE_OBJ: &str = "# cube\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
        vn 0 0 1\nf 1 4 3 2\nf 5/1/1 6/1/1 7/1/1 8/1/1\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf -4 -8 -5 -1\n";

    #[test]
    fn obj_cube() {
        let m = parse_obj(CUBE_OBJ.as_bytes()).unwrap();
        assert_eq!(m.vertices.len(), 8);
        assert_eq!(m.triangles.len(), 12);
        assert!((m.area() - 6.0).abs() < 1e-5);
        let e = parse_obj(b"v 0 0 0\nv 1 0 0\nf 1 2 3\n").unwrap_err();
        assert_eq!(e.at, "line 3");
        let e = parse_obj(b"v 0 zero 0\n").unwrap_err();
        assert!(e.what.contains("zero"));
    }

    #[test]
    fn stl_both_encodings() {
        let ascii = b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        let m = parse_stl(ascii).unwrap();
        assert_eq!(m.triangles.len(), 1);
        assert!((m.area() - 0.5).abs() < 1e-6);

        let mut bin = b"solid but binary".to_vec();
        bin.resize(80, 0);
        bin.extend_from_slice(&1u32.to_le_bytes());
        bin.extend_from_slice(&[0u8; 12]);
        for v in [[0.0f32, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
            for c in v {
                bin.extend_from_slice(&c.to_le_bytes());
            }
        }
        bin.extend_from_slice(&[0u8; 2]);
        let m = parse_stl(&bin).unwrap();
        assert!((m.area() - 1.0).abs() < 1e-6);
        let e = parse_stl(&bin[..100]).unwrap_err();
        assert!(e.what.contains("declares 1"), "{e}");
    }

    #[test]
    fn read_mesh_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("broken.obj");
        std::fs::write(&p, "v 0 0 0\n").unwrap();
        let msg = read_mesh(&p).unwrap_err().to_string();
        assert!(
            msg.contains("broken.obj") && msg.contains("no triangles"),
            "{msg}"
        );
        let p = dir.path().join("cube.obj");
        std::fs::write(&p, CUBE_OBJ).unwrap();
        assert_eq!(read_mesh(&p).unwrap().triangles.len(), 12);
    }
}
