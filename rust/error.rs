//! The errors the core reports. Every message names what was wrong, and for a
//! file, the file (and the line, vertex or face where it is known).

use std::fmt;
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// An input file does not exist.
    NotFound(PathBuf),
    /// A malformed OBJ (or a mesh with nothing to draw), with the file it came from.
    Obj { path: PathBuf, message: String },
    /// A malformed PLY or STL file (or one with nothing to draw, or of an unknown format).
    MeshFile { path: PathBuf, message: String },
    /// Reading or writing a file failed.
    Io { path: PathBuf, message: String },
    /// An argument or array is out of its valid range.
    Invalid(String),
    /// The render was stopped through its cancel flag.
    Cancelled,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::NotFound(p) => write!(f, "{}: no such file", p.display()),
            Error::Obj { path, message } => write!(f, "{}: {message}", path.display()),
            Error::Io { path, message } | Error::MeshFile { path, message } => write!(f, "{}: {message}", path.display()),
            Error::Invalid(m) => f.write_str(m),
            Error::Cancelled => f.write_str("render cancelled"),
        }
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;
