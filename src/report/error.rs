//! What can stop `backstep reproduce`, each with the part of the report it concerns.

use std::path::PathBuf;

/// An error of the reproduction: its message names the argument, preset, study or file.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// An argument of `backstep reproduce` out of its range.
    #[error("{flag} {requirement}")]
    Argument {
        flag: &'static str,
        requirement: String,
    },
    /// A preset with the report's overrides did not validate.
    #[error("{preset}: {problems}")]
    Spec { preset: String, problems: String },
    /// A study stopped before its end, or lacks what the report reads from it.
    #[error("{0}")]
    Study(String),
    /// The statistics of a study have no variant of this name.
    #[error("the statistics have no variant `{0}`")]
    MissingVariant(String),
    /// A file or folder could not be written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error("{path}: {message}")]
    Figure { path: PathBuf, message: String },
    /// The document's template did not render (a fault of the report, not of its input).
    #[error("the report's template: {0:#}")]
    Template(#[from] minijinja::Error),
}

impl ReportError {
    /// An error writing `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> ReportError {
        let path = path.into();
        move |source| ReportError::Io { path, source }
    }

    pub fn study(message: impl Into<String>) -> ReportError {
        ReportError::Study(message.into())
    }
}
