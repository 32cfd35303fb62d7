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

pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, FileError> {
    std::fs::read(path).map_err(|e| FileError::io(path, e))
}

pub(crate) fn write_bytes(path: &Path, data: &[u8]) -> Result<(), FileError> {
    std::fs::write(path, data).map_err(|e| FileError::io(path, e))
}
