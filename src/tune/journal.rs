//! The study's store: an append-only journal (`study.jsonl`, one JSON record per line) that
//! every worker — threads of one process, processes on one machine, machines sharing the folder
//! — reads and appends to under an exclusive file lock.
//!
//! Why a journal: it is Optuna's `JournalFileStorage` design, which needs nothing but a file
//! system with working locks (local disks; NFSv4 and Lustre pass `flock` on to the server), no
//! database server and no C library, and the whole history stays readable by a person. A
//! worker's decision (which training to claim) is made while it holds the lock, from the whole
//! journal, so two workers never claim the same trial × rung. A claim stays valid while its
//! process lives: on the same machine that is checked directly (the process id and its start
//! time, so a reused id does not count), elsewhere by the process's heartbeat, appended every
//! `BEAT_S` and trusted for `LEASE_S`. A killed worker's claim thus lapses and its training is
//! picked up again — from its last checkpoint, since each trial's training resumes on its own.
//!
//! A worker killed while appending leaves at most a torn line, cut short; it is ignored, and the
//! next append starts on a new line.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::RungResult;

/// Seconds between a worker process's heartbeats.
pub const BEAT_S: f64 = 30.0;

/// Seconds a claim of a process on another machine stays valid after its last heartbeat.
pub const LEASE_S: f64 = 120.0;

/// A worker process: where it runs and which process it is.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Process {
    /// The machine's host name.
    pub host: String,
    /// The process id.
    pub pid: u32,
    /// The process's start time in clock ticks since boot (Linux; 0 where unknown), which tells
    /// a live process from a later one that reuses its id.
    pub started: u64,
}

impl Process {
    /// This process.
    pub fn this() -> Process {
        let pid = std::process::id();
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .or_else(|| std::env::var("HOSTNAME").ok())
            .map(|h| h.trim().to_string())
            .filter(|h| !h.is_empty())
            .unwrap_or_else(|| "localhost".to_string());
        Process {
            host,
            pid,
            started: start_ticks(pid).unwrap_or(0),
        }
    }
}

/// A process's start time from `/proc/<pid>/stat`, or None when it is not running (or a zombie).
fn start_ticks(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: split after it.
    let (_, rest) = stat.rsplit_once(')')?;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // rest starts at field 3 (state); field 22 is the start time.
    if fields.first() == Some(&"Z") {
        return None;
    }
    fields.get(19)?.parse().ok()
}

/// One line of the journal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Entry {
    /// The first line: which tune config the study belongs to.
    Study {
        /// The tune config's fingerprint.
        fingerprint: u64,
    },
    /// A worker took a trial × rung's training.
    Claim {
        /// Trial index.
        trial: usize,
        /// Rung index.
        rung: usize,
        /// The claiming process.
        process: Process,
        /// Unix time of the claim (s).
        at: f64,
    },
    /// A training finished (its score may be None: a failed trial).
    Done {
        /// The result.
        result: RungResult,
        /// The baseline's score against itself, as that training measured it.
        baseline_score: Option<f64>,
    },
    /// A worker gave a claim up after an error; another may take it.
    Release {
        /// Trial index.
        trial: usize,
        /// Rung index.
        rung: usize,
    },
    /// A worker process is alive.
    Beat {
        /// The process.
        process: Process,
        /// Unix time (s).
        at: f64,
    },
}

/// Seconds since the Unix epoch.
pub fn now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// What the journal says at one moment, seen by one process.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Snapshot {
    /// Every finished trial × rung (the first result of each).
    pub finished: BTreeMap<(usize, usize), RungResult>,
    /// The trial × rung trainings claimed by a live process and not finished.
    pub running: BTreeSet<(usize, usize)>,
    /// The baseline's score, once a training measured it.
    pub baseline_score: Option<f64>,
    /// Distinct processes that ever claimed a training.
    pub workers: usize,
}

impl Snapshot {
    /// Replays `entries` at Unix time `now` for the process `here`.
    pub fn replay(entries: &[Entry], now: f64, here: &Process) -> Snapshot {
        let mut snapshot = Snapshot::default();
        let mut last_seen: BTreeMap<&Process, f64> = BTreeMap::new();
        let mut claims: BTreeMap<(usize, usize), &Process> = BTreeMap::new();
        for entry in entries {
            match entry {
                Entry::Study { .. } => {}
                Entry::Claim {
                    trial,
                    rung,
                    process,
                    at,
                } => {
                    claims.insert((*trial, *rung), process);
                    let seen = last_seen.entry(process).or_insert(*at);
                    *seen = seen.max(*at);
                }
                Entry::Beat { process, at } => {
                    let seen = last_seen.entry(process).or_insert(*at);
                    *seen = seen.max(*at);
                }
                Entry::Done {
                    result,
                    baseline_score,
                } => {
                    let key = (result.trial, result.rung);
                    claims.remove(&key);
                    snapshot
                        .finished
                        .entry(key)
                        .or_insert_with(|| result.clone());
                    snapshot.baseline_score = snapshot.baseline_score.or(*baseline_score);
                }
                Entry::Release { trial, rung } => {
                    claims.remove(&(*trial, *rung));
                }
            }
        }
        snapshot.workers = last_seen.len();
        snapshot.running = claims
            .into_iter()
            .filter(|(key, process)| {
                !snapshot.finished.contains_key(key)
                    && alive(process, last_seen.get(process).copied(), now, here)
            })
            .map(|(key, _)| key)
            .collect();
        snapshot
    }
}

/// Whether `process` still runs: itself; on this machine, by its process table entry; on
/// another, by a heartbeat within the lease.
fn alive(process: &Process, last_seen: Option<f64>, now: f64, here: &Process) -> bool {
    if process == here {
        return true;
    }
    if process.host == here.host && here.started != 0 {
        return start_ticks(process.pid) == Some(process.started);
    }
    last_seen.is_some_and(|seen| now - seen < LEASE_S)
}

/// The journal file of a study.
#[derive(Debug, Clone)]
pub struct Journal {
    path: PathBuf,
}

impl Journal {
    /// Opens the journal at `path`, starting it for `fingerprint` when it is new; a journal of
    /// another study is an error.
    pub fn open(path: &Path, fingerprint: u64) -> anyhow::Result<Journal> {
        let journal = Journal {
            path: path.to_path_buf(),
        };
        let first = journal.update(|entries| {
            let first = entries.first().cloned();
            let new = first.is_none().then_some(Entry::Study { fingerprint });
            (new, first)
        })?;
        match first {
            None => Ok(journal),
            Some(Entry::Study { fingerprint: f }) if f == fingerprint => Ok(journal),
            Some(_) => anyhow::bail!(
                "{} holds a tune with a different config; use another name or --out, or remove it",
                path.parent().unwrap_or(path).display()
            ),
        }
    }

    /// Appends one entry.
    pub fn append(&self, entry: Entry) -> anyhow::Result<()> {
        self.update(|_| (Some(entry), ()))
    }

    /// Reads the whole journal and appends what `decide` returns, all under the exclusive lock:
    /// a decision is made on the journal as it is, and no other worker's entry comes between.
    pub fn update<T>(
        &self,
        decide: impl FnOnce(&[Entry]) -> (Option<Entry>, T),
    ) -> anyhow::Result<T> {
        let mut file = File::options()
            .read(true)
            .append(true)
            .create(true)
            .open(&self.path)
            .with_context(|| format!("cannot open the study journal {}", self.path.display()))?;
        file.lock()
            .with_context(|| format!("cannot lock {}", self.path.display()))?;
        let mut text = String::new();
        file.rewind()?;
        file.read_to_string(&mut text)
            .with_context(|| format!("cannot read {}", self.path.display()))?;
        let entries = self.parse(&text)?;
        let (entry, value) = decide(&entries);
        if let Some(entry) = entry {
            let mut line = if text.is_empty() || text.ends_with('\n') {
                String::new()
            } else {
                "\n".to_string()
            };
            line.push_str(&serde_json::to_string(&entry)?);
            line.push('\n');
            file.write_all(line.as_bytes())
                .and_then(|()| file.sync_data())
                .with_context(|| format!("cannot append to {}", self.path.display()))?;
        }
        Ok(value)
    }

    /// Every entry; a torn line (cut short: a worker killed while appending) is left out.
    fn parse(&self, text: &str) -> anyhow::Result<Vec<Entry>> {
        let mut entries = Vec::new();
        for (i, line) in text.split('\n').enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            match serde_json::from_str(line) {
                Ok(entry) => entries.push(entry),
                Err(e) if e.is_eof() => {}
                Err(e) => anyhow::bail!("{}: line {}: {e}", self.path.display(), i + 1),
            }
        }
        Ok(entries)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn process(host: &str, pid: u32) -> Process {
        Process {
            host: host.into(),
            pid,
            started: 1,
        }
    }

    fn claim(trial: usize, process: &Process, at: f64) -> Entry {
        Entry::Claim {
            trial,
            rung: 0,
            process: process.clone(),
            at,
        }
    }

    fn done(trial: usize, score: f64) -> Entry {
        Entry::Done {
            result: RungResult {
                rung: 0,
                trial,
                epochs: 1,
                score: Some(score),
                wall_s: 0.0,
            },
            baseline_score: Some(8.0),
        }
    }

    #[test]
    fn claims_of_other_machines_lapse_without_heartbeats() {
        let here = Process::this();
        let far = process("elsewhere", 7);
        let entries = vec![
            Entry::Study { fingerprint: 1 },
            claim(0, &far, 100.0),
            claim(1, &here, 100.0),
            done(0, 3.0),
            claim(2, &far, 110.0),
        ];
        let s = Snapshot::replay(&entries, 150.0, &here);
        assert_eq!(s.running, BTreeSet::from([(1, 0), (2, 0)]));
        assert_eq!(s.finished[&(0, 0)].score, Some(3.0));
        assert_eq!(s.baseline_score, Some(8.0));
        assert_eq!(s.workers, 2);
        // After the lease, the far claim lapses unless a heartbeat came.
        let late = 110.0 + LEASE_S + 1.0;
        assert_eq!(
            Snapshot::replay(&entries, late, &here).running,
            BTreeSet::from([(1, 0)])
        );
        let mut beating = entries.clone();
        beating.push(Entry::Beat {
            process: far.clone(),
            at: late - 10.0,
        });
        assert!(
            Snapshot::replay(&beating, late, &here)
                .running
                .contains(&(2, 0))
        );
    }

    #[test]
    fn a_dead_process_on_this_machine_holds_nothing() {
        let here = Process::this();
        if here.started == 0 {
            return; // no process table to look at (not Linux)
        }
        let mut gone = here.clone();
        gone.pid = u32::MAX - 1;
        let mut reused = here.clone();
        reused.pid = 1;
        reused.started = u64::MAX;
        let entries = vec![claim(0, &gone, now()), claim(1, &reused, now())];
        let s = Snapshot::replay(&entries, now(), &here);
        assert!(s.running.is_empty(), "{s:?}");
    }

    #[test]
    fn the_journal_keeps_every_append_and_skips_a_torn_line() {
        let dir = std::env::temp_dir().join(format!("dbtrain_journal_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("study.jsonl");
        let _ = std::fs::remove_file(&path);
        let journal = Journal::open(&path, 42).unwrap();
        std::thread::scope(|s| {
            for t in 0..8 {
                let journal = journal.clone();
                s.spawn(move || journal.append(done(t, t as f64)).unwrap());
            }
        });
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("{\"op\":\"do");
        std::fs::write(&path, text).unwrap();
        journal.append(done(8, 8.0)).unwrap();
        let s = journal.update(|e| (None, Snapshot::replay(e, now(), &Process::this())));
        assert_eq!(s.unwrap().finished.len(), 9);
        assert!(Journal::open(&path, 43).is_err(), "another study's journal");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
