//! Resumable long jobs (`dataset`, `bench`): each finished work item is one msgpack part file,
//! written atomically and stamped with the fingerprint of the config that made it, so that a
//! rerun skips what is done and never mixes the results of two configs.

use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::{InputError, write_atomic};

/// A part's stamp: the fingerprint of the config that made it.
pub trait Stamped {
    /// The fingerprint stored in the part.
    fn fingerprint(&self) -> u64;
}

/// Reads the part at `path` (a `kind` part file) and checks that it was made with the config of
/// `fingerprint`; None when there is no such file.
pub fn read_part<T: DeserializeOwned + Stamped>(
    path: &Path,
    fingerprint: u64,
    kind: &str,
) -> Result<Option<T>, InputError> {
    let bytes = match std::fs::read(path) {
        Ok(bytes) => bytes,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(InputError::io(path, e)),
    };
    let part: T = rmp_serde::from_slice(&bytes).map_err(|e| InputError::Syntax {
        file: path.display().to_string(),
        message: format!("not a {kind} part file: {e}"),
    })?;
    if part.fingerprint() != fingerprint {
        return Err(InputError::field(
            &path.display().to_string(),
            "fingerprint",
            format!(
                "was written with a different {kind} config; use another name or --out, or remove the folder"
            ),
        ));
    }
    Ok(Some(part))
}

/// Checks, before a run writes anything into its folder, that the parts already in `dir` were
/// made with the config of `fingerprint`, so that a rerun with another config leaves the folder
/// as it was. One part stands for all: a run writes parts only after this check passed, all with
/// its own fingerprint.
pub fn check_folder<T: DeserializeOwned + Stamped>(
    dir: &Path,
    fingerprint: u64,
    kind: &str,
) -> Result<(), InputError> {
    if !dir.is_dir() {
        return Ok(()); // a new folder (creating it is the caller's job, with its own error)
    }
    let entries = std::fs::read_dir(dir).map_err(|e| InputError::io(dir, e))?;
    let first = entries
        .filter_map(Result::ok)
        .map(|entry| entry.path())
        .filter(|path| path.extension().is_some_and(|e| e == "msgpack"))
        .min();
    match first {
        Some(path) => read_part::<T>(&path, fingerprint, kind).map(|_| ()),
        None => Ok(()),
    }
}

/// Writes `part` to `path` atomically.
pub fn write_part<T: Serialize>(path: &Path, part: &T) -> Result<(), InputError> {
    let bytes = rmp_serde::to_vec_named(part).map_err(|e| InputError::Syntax {
        file: path.display().to_string(),
        message: format!("cannot encode the part: {e}"),
    })?;
    write_atomic(path, &bytes)
}
