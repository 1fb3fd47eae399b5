//! Errors of the `.vdb` reader.
//!
//! A [`Problem`] is what the low-level parsers produce (a file offset and a
//! message); [`VdbError`] adds the file and grid names when it leaves the
//! reader, so every message a user sees says which file, which grid, where and
//! what is wrong.

use std::fmt;
use std::path::{Path, PathBuf};

/// A problem at an absolute byte offset of the file.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    pub(crate) offset: Option<u64>,
    pub(crate) message: String,
    /// The bytes ran out (the directory reader then retries with more bytes).
    pub(crate) truncated: bool,
}

impl Problem {
    pub(crate) fn at(offset: u64, message: impl Into<String>) -> Self {
        Problem { offset: Some(offset), message: message.into(), truncated: false }
    }
    pub(crate) fn new(message: impl Into<String>) -> Self {
        Problem { offset: None, message: message.into(), truncated: false }
    }
    pub(crate) fn truncated(offset: u64, message: impl Into<String>) -> Self {
        Problem { truncated: true, ..Problem::at(offset, message) }
    }
}

/// An error reading a `.vdb` file: the file, the grid (when one is involved),
/// the byte offset (when known) and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct VdbError {
    pub path: PathBuf,
    pub grid: Option<String>,
    pub offset: Option<u64>,
    pub message: String,
}

impl VdbError {
    pub(crate) fn from_problem(path: &Path, grid: Option<&str>, p: Problem) -> Self {
        VdbError {
            path: path.to_path_buf(),
            grid: grid.map(str::to_owned),
            offset: p.offset,
            message: p.message,
        }
    }
}

impl fmt::Display for VdbError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some(g) = &self.grid {
            write!(f, ": grid '{g}'")?;
        }
        if let Some(o) = self.offset {
            write!(f, ": at byte {o}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for VdbError {}
