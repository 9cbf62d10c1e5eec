//! What the model file and the calibration file share: a versioned JSON document read,
//! parsed, validated and written with errors that name the file and the field (a JSON path
//! such as `layers[0].weights[3][1]`), so that both read alike.

use std::path::{Path, PathBuf};

/// The field-level problems of one kind of file, and how that kind is named in messages.
pub trait FileProblem: std::fmt::Display + std::fmt::Debug {
    /// The kind of file, for messages (`"model file"`).
    const FILE: &'static str;
}

/// A JSON file that could not be read, parsed, validated or written; `P` says what can be
/// wrong with one of its fields.
#[derive(Debug, thiserror::Error)]
pub enum JsonFileError<P: FileProblem> {
    /// The file could not be read.
    #[error("{}: cannot read {}: {source}", path.display(), P::FILE)]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("{}: cannot write {}: {source}", path.display(), P::FILE)]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not JSON of the expected shape (syntax error, missing or unknown field,
    /// wrong type). `field` is the JSON path where parsing stopped.
    #[error("{}: field `{field}`: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// JSON path of the offending element (`.` for the document root).
        field: String,
        /// What serde found wrong, with line and column.
        message: String,
    },
    /// The file parsed but a field holds an unusable value.
    #[error("{}: field `{field}`: {problem}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// JSON path of the offending field.
        field: String,
        /// What is wrong with it.
        problem: P,
    },
}

impl<P: FileProblem> JsonFileError<P> {
    /// The JSON path of the field at fault, when the error is about a field.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Parse { field, .. } | Self::Invalid { field, .. } => Some(field),
            Self::Read { .. } | Self::Write { .. } => None,
        }
    }
}

/// The text of the file at `path`.
pub(crate) fn read<P: FileProblem>(path: &Path) -> Result<String, JsonFileError<P>> {
    std::fs::read_to_string(path).map_err(|source| JsonFileError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Deserialises JSON text, or says at which field it failed and why: the JSON path of the
/// field (`"" (empty key)` for a key `""`, whose path would otherwise print as nothing) and
/// the message. `path` only labels the error.
pub(crate) fn parse<T, P>(text: &str, path: &Path) -> Result<T, JsonFileError<P>>
where
    T: serde::de::DeserializeOwned,
    P: FileProblem,
{
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let mut field = e.path().to_string();
        if field.is_empty() {
            field = "\"\" (empty key)".to_owned();
        }
        JsonFileError::Parse {
            path: path.to_path_buf(),
            field,
            message: e.into_inner().to_string(),
        }
    })
}

/// Pretty-printed JSON of `value` with a final newline.
pub(crate) fn to_pretty<T: serde::Serialize>(value: &T) -> String {
    // The files are plain structs of numbers and strings, which always serialise.
    let mut s = serde_json::to_string_pretty(value).unwrap_or_default();
    s.push('\n');
    s
}

/// Writes `text` to `path`.
pub(crate) fn write<P: FileProblem>(path: &Path, text: &str) -> Result<(), JsonFileError<P>> {
    std::fs::write(path, text).map_err(|source| JsonFileError::Write {
        path: path.to_path_buf(),
        source,
    })
}
