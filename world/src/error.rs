//! The errors of the world crate: a file that cannot be read, or content that is not valid.

use cloud::io::FileError;

#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error(transparent)]
    File(#[from] FileError),
    /// `origin` names the file (or the built-in), `what` the field and what is wrong with it.
    #[error("{origin}: {what}")]
    Invalid { origin: String, what: String },
}

impl WorldError {
    pub fn invalid(origin: impl std::fmt::Display, what: impl Into<String>) -> Self {
        Self::Invalid {
            origin: origin.to_string(),
            what: what.into(),
        }
    }
}
