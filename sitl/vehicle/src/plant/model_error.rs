//! What a model load or change can go wrong with, and where: the file, line and key an error
//! names. Shared by the model (`model.rs`) and its file parser (`model_file.rs`), so that
//! neither imports the other's internals.

use std::fmt;
use std::path::PathBuf;

/// Where a value came from: a file and, when known, a line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Origin {
    pub file: String,
    pub line: Option<usize>,
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{line}: ", self.file),
            None => write!(f, "{}: ", self.file),
        }
    }
}

/// Renders an optional origin as a `file:line: ` prefix (empty for an override from code).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct At(pub Option<Origin>);

impl fmt::Display for At {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.0 {
            Some(origin) => origin.fmt(f),
            None => Ok(()),
        }
    }
}

/// Why a model could not be loaded or changed.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read model file {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{at}{message}")]
    Syntax { at: At, message: String },
    #[error("{at}unknown model coefficient `{key}` (known keys: {known})")]
    UnknownKey { at: At, key: String, known: String },
    #[error(
        "{at}model form {form:?}: the forms are \"prestero\" (REMUS, Table B.1) and \"healey-lienard\" (NPS AUV II)"
    )]
    UnknownForm { at: At, form: String },
    #[error("{at}coefficient `{key}`: {rule}")]
    Entry { at: At, key: String, rule: String },
    #[error("{at}coefficient `{key}` is missing (every key of the model must be given)")]
    MissingKey { at: At, key: String },
    #[error("{at}coefficient `{key}` = {value}: {rule}")]
    BadValue {
        at: At,
        key: String,
        value: f64,
        rule: String,
    },
    #[error("{at}mass matrix {rule}")]
    MassMatrix { at: At, rule: String },
    #[error("model name {name:?} must be letters, digits, `-` or `_`")]
    BadName { name: String },
    #[error("no model {name:?}: {path} does not exist")]
    UnknownModel { name: String, path: PathBuf },
}

/// Unit and source of one coefficient, as the model file states them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CoefficientInfo {
    pub unit: String,
    pub source: String,
}
