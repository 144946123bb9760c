//! Errors about user input: every one names the file and the field it is about.

use std::path::{Path, PathBuf};

/// A problem with an input file or an output path.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// A field has a missing, malformed or out-of-range value.
    #[error("{file}: {field}: {message}")]
    Field {
        /// The file (or `command line`).
        file: String,
        /// The field, as a path such as `robots[0].start`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The file is not valid YAML/TOML or does not have the expected structure.
    #[error("{file}: {message}")]
    Syntax {
        /// The file (or `command line`).
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The file cannot be read or written.
    #[error("{path}: {reason}")]
    Io {
        /// The path concerned.
        path: PathBuf,
        /// The underlying I/O error (in the message, not a separate source, so that an error
        /// chain does not print it twice).
        reason: std::io::Error,
    },
}

impl InputError {
    /// An error about `field` of `file`.
    pub fn field(file: &str, field: impl Into<String>, message: impl Into<String>) -> Self {
        InputError::Field {
            file: file.to_string(),
            field: field.into(),
            message: message.into(),
        }
    }

    /// The same error with `prefix` before its field name (for a section nested in a file,
    /// e.g. `planner.`); other errors unchanged.
    pub fn in_section(self, prefix: &str) -> Self {
        self.map_field(|field, message| (format!("{prefix}{field}"), message))
    }

    /// A field error with its field and message rewritten by `f`; other errors unchanged.
    pub fn map_field(self, f: impl FnOnce(String, String) -> (String, String)) -> Self {
        match self {
            InputError::Field {
                file,
                field,
                message,
            } => {
                let (field, message) = f(field, message);
                InputError::Field {
                    file,
                    field,
                    message,
                }
            }
            other => other,
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        InputError::Io {
            path: path.to_path_buf(),
            reason: source,
        }
    }
}

/// Parses TOML config text into `T`; a syntax or structure error names `file`.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T, InputError> {
    toml::from_str(text).map_err(|e| InputError::Syntax {
        file: file.to_string(),
        message: e.to_string(),
    })
}

/// Checks a config's `robot` field: an embedded robot type name.
pub fn check_robot(file: &str, robot: &str) -> Result<(), InputError> {
    crate::robot::robot_by_name(robot)
        .map(|_| ())
        .map_err(|e| InputError::field(file, "robot", e.to_string()))
}

/// Checks a config's `name` field, which becomes an output folder name: not empty, no path
/// separators, no leading dot.
pub fn check_name(file: &str, name: &str) -> Result<(), InputError> {
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        return Err(InputError::field(
            file,
            "name",
            format!("'{name}' cannot be a folder name (no slashes, no leading dot)"),
        ));
    }
    Ok(())
}
