//! Resumable long jobs (`dataset`, `bench`): each finished work item is one msgpack part file,
//! written atomically and stamped with the fingerprint of the config that made it, so that a
//! rerun skips what is done and never mixes the results of two configs. `Job` is the skeleton
//! both jobs share: skip the done units, run the others in parallel, collect every part.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;
use indicatif::ProgressBar;
use rayon::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::InputError;
use crate::files::write_atomic;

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

/// The units of a job that are left to do (`Job::pending`).
pub struct Pending<U> {
    /// The units without a part, in order: what this run does.
    pub units: Vec<U>,
    /// How many units earlier runs did.
    pub skipped: usize,
}

impl<U> Pending<U> {
    /// `setup()` when a unit is left, else the empty (default) value: what the units need (the
    /// baseline libraries) is built only when there is work, so that a rerun of a finished job
    /// is quick.
    pub fn setup<T: Default>(&self, setup: impl FnOnce() -> T) -> T {
        if self.units.is_empty() {
            T::default()
        } else {
            setup()
        }
    }
}

/// A resumable job over work units `U`: its kind (`dataset`, `bench`: named in errors), the
/// fingerprint of its config, and `part_path`, where the part of a unit goes. Its methods are
/// the steps of every run: `pending` (what is left), `run` (do it), `collect` (read it all).
pub struct Job<F> {
    /// The kind of job, for errors: "not a {kind} part file".
    pub kind: &'static str,
    /// The fingerprint every part of this job carries.
    pub fingerprint: u64,
    /// The part file of a unit.
    pub part_path: F,
}

impl<F> Job<F> {
    /// The units, in order, whose part is not there yet; an error when a part that is there was
    /// made with another config (or cannot be read).
    pub fn pending<U: Copy, P: DeserializeOwned + Stamped>(
        &self,
        units: &[U],
    ) -> Result<Pending<U>, InputError>
    where
        F: Fn(&U) -> PathBuf,
    {
        let mut pending = Vec::new();
        for unit in units {
            let path = (self.part_path)(unit);
            if read_part::<P>(&path, self.fingerprint, self.kind)?.is_none() {
                pending.push(*unit);
            }
        }
        Ok(Pending {
            skipped: units.len() - pending.len(),
            units: pending,
        })
    }

    /// Does every unit of `pending` in parallel on the current rayon pool: `work` makes its part
    /// with the state of its worker thread (`init`, once per thread), the part is written
    /// atomically, then `finished(part, n)` (n: units finished in this run so far) gives `bar`
    /// its new message and `bar` advances by one. The first error stops the run; otherwise `bar`
    /// is cleared at the end.
    pub fn run<U: Sync, P, S>(
        &self,
        pending: &Pending<U>,
        bar: &ProgressBar,
        init: impl Fn() -> S + Sync + Send,
        work: impl Fn(&mut S, &U) -> anyhow::Result<P> + Sync + Send,
        finished: impl Fn(&P, usize) -> String + Sync + Send,
    ) -> anyhow::Result<()>
    where
        F: Fn(&U) -> PathBuf + Sync,
        P: Serialize,
    {
        let done = AtomicUsize::new(0);
        pending
            .units
            .par_iter()
            .try_for_each_init(init, |state, unit| -> anyhow::Result<()> {
                let part = work(state, unit)?;
                write_part(&(self.part_path)(unit), &part)?;
                let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                bar.set_message(finished(&part, n));
                bar.inc(1);
                Ok(())
            })?;
        bar.finish_and_clear();
        Ok(())
    }

    /// The part of every unit, in order, once all are written (by this run or earlier ones).
    pub fn collect<U, P: DeserializeOwned + Stamped>(&self, units: &[U]) -> anyhow::Result<Vec<P>>
    where
        F: Fn(&U) -> PathBuf,
    {
        units
            .iter()
            .map(|unit| {
                let path = (self.part_path)(unit);
                read_part(&path, self.fingerprint, self.kind)?
                    .with_context(|| format!("{} vanished during the run", path.display()))
            })
            .collect()
    }
}
