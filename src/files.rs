//! Reading and writing files: whole text files read with the path named on failure, and every
//! output written atomically (temp file + rename), so an interruption never leaves a half-written
//! file or loses the one before.

use std::path::{Path, PathBuf};

use crate::error::InputError;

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
