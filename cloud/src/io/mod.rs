//! Point-cloud and mesh files: PCD (ascii, binary, binary_compressed) and PLY (ascii, binary either endian).
//!
//! Parsers work on bytes so that fuzzers and tests need no file; `read_*` wrap them and name
//! the file in every error. Every error says where in the file it is (line or byte offset).

mod bytes;
pub mod pcd;
pub mod ply;

use std::path::{Path, PathBuf};

pub use pcd::{
    encode_pcd_fields, parse_pcd, read_pcd, write_pcd, write_pcd_fields, PcdData, PcdEncoding,
    PcdFields,
};
pub use ply::{parse_ply, read_ply, write_ply, PlyData, PlyEncoding};

/// What is wrong inside a file's bytes; `at` says where (a line or a byte offset).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{at}: {what}")]
pub struct ParseError {
    pub at: String,
    pub what: String,
}

impl ParseError {
    pub fn line(line: usize, what: impl Into<String>) -> Self {
        Self {
            at: format!("line {line}"),
            what: what.into(),
        }
    }
    pub fn byte(offset: usize, what: impl Into<String>) -> Self {
        Self {
            at: format!("byte {offset}"),
            what: what.into(),
        }
    }
}

/// A file that could not be read, parsed or written.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{}: {cause}", path.display())]
    Parse { path: PathBuf, cause: ParseError },
}

impl FileError {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            cause: source,
        }
    }
    pub fn parse(path: &Path, source: ParseError) -> Self {
        Self::Parse {
            path: path.to_path_buf(),
            cause: source,
        }
    }
}

/// The extensions [`read_cloud`] takes.
pub const CLOUD_EXTENSIONS: [&str; 2] = ["pcd", "ply"];

/// A cloud file — PCD (any encoding) or PLY, by its extension — as points, with its
/// organisation and colour when it has them.
pub fn read_cloud(path: &Path) -> Result<PcdData, FileError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "pcd" => read_pcd(path),
        "ply" => Ok(PcdData::from_points(read_ply(path)?.vertices)),
        _ => Err(FileError::parse(
            path,
            ParseError {
                at: "its name".into(),
                what: "expected a .pcd or .ply file".into(),
            },
        )),
    }
}

/// A data file's bytes. An empty file, or a Git LFS or git-annex pointer where the data should
/// be (a dataset cloned without its large files), is an error that says so, rather than a
/// parse error at line 1.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, FileError> {
    let bytes = std::fs::read(path).map_err(|e| FileError::io(path, e))?;
    let whole = |what: &str| {
        FileError::parse(
            path,
            ParseError {
                at: "the whole file".into(),
                what: what.into(),
            },
        )
    };
    if bytes.is_empty() {
        return Err(whole("the file is empty (0 bytes)"));
    }
    if bytes.starts_with(b"version https://git-lfs.github.com/spec/") {
        return Err(whole(
            "a Git LFS pointer, not the data: fetch it with `git lfs pull`",
        ));
    }
    let annex = b"/annex/objects/";
    if bytes.len() < 1024 && bytes.windows(annex.len()).any(|w| w == annex) {
        return Err(whole(
            "a git-annex pointer, not the data: fetch it with `git annex get`",
        ));
    }
    Ok(bytes)
}

pub(crate) fn write_bytes(path: &Path, data: &[u8]) -> Result<(), FileError> {
    std::fs::write(path, data).map_err(|e| FileError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_file_or_a_pointer_is_named_for_what_it_is() {
        let dir = tempfile::tempdir().unwrap();
        let cases: [(&str, &[u8], &str); 3] = [
            ("empty.pcd", b"", "empty"),
            (
                "lfs.pcd",
                b"version https://git-lfs.github.com/spec/v1\noid sha256:4d7a\nsize 123\n",
                "git lfs pull",
            ),
            (
                "annex.ply",
                b"/annex/objects/SHA256E-s123--4d7a.ply\n",
                "git annex get",
            ),
        ];
        for (name, bytes, says) in cases {
            let path = dir.path().join(name);
            std::fs::write(&path, bytes).unwrap();
            let err = read_cloud(&path).unwrap_err().to_string();
            assert!(err.contains(says) && err.contains(name), "{name}: {err}");
        }
    }
}
