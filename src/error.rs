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
    #[error("{path}: {source}")]
    Io {
        /// The path concerned.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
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
        match self {
            InputError::Field {
                file,
                field,
                message,
            } => InputError::Field {
                file,
                field: format!("{prefix}{field}"),
                message,
            },
            other => other,
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        InputError::Io {
            path: path.to_path_buf(),
            source,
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

/// Reads a whole text file, naming the path on failure.
pub fn read_text(path: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(path).map_err(|e| InputError::io(path, e))
}

/// Writes `bytes` to `path` atomically (a uniquely named temp file in the same folder, synced to
/// disk, then renamed over `path`), so a reader never sees a half-written file, an interrupted
/// write leaves the old file intact, and processes sharing a folder (shards on several hosts)
/// never write into each other's temp files.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), InputError> {
    use std::io::Write as _;
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let dir = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(|e| InputError::io(&dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_string());
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let (tmp, mut file) = loop {
        let tmp = dir.join(format!(
            ".{name}.tmp{}-{nanos:09}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
        {
            Ok(file) => break (tmp, file),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(InputError::io(&tmp, e)),
        }
    };
    let written = file.write_all(bytes).and_then(|()| file.sync_all());
    drop(file);
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(InputError::io(&tmp, e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        InputError::io(path, e)
    })
}
