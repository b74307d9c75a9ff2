//! The one error type of the crate; every kind names the file it was writing.

use std::path::PathBuf;

/// Why a report file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Creating or writing the file failed.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The caller's data cannot be written as asked (lengths disagree, an index is out of
    /// range, a value the format cannot hold); `reason` says which field and entry.
    #[error("invalid data for {}: {reason}", path.display())]
    InvalidData { path: PathBuf, reason: String },
    /// Drawing the image failed (in `plotters`, e.g. the embedded font could not be loaded).
    #[error("cannot draw {}: {message}", path.display())]
    Draw { path: PathBuf, message: String },
    /// Encoding the PNG failed.
    #[error("cannot encode PNG {}: {source}", path.display())]
    Png {
        path: PathBuf,
        #[source]
        source: png::EncodingError,
    },
}

impl ReportError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn invalid(path: &std::path::Path, reason: impl Into<String>) -> Self {
        Self::InvalidData {
            path: path.to_path_buf(),
            reason: reason.into(),
        }
    }

    pub(crate) fn draw(path: &std::path::Path, message: impl std::fmt::Display) -> Self {
        Self::Draw {
            path: path.to_path_buf(),
            message: message.to_string(),
        }
    }
}
