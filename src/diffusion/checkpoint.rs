//! Checkpoints: a directory with `model.bin` (weights), `optimizer.bin` (Adam state; burn
//! `BinFileRecorder`, full precision) and `checkpoint.json` (config, normalizers, epoch, the
//! caller's `meta`, and the size and hash of both `.bin` files). Saving is atomic; loading checks
//! the hashes (truncation, corruption, files from another checkpoint) and the weight shapes
//! against the config before burn uses them, so a bad checkpoint is an `Err`, not a panic or a
//! silently different network. (A file crafted to match the hash while malformed inside could
//! still make burn panic; that is not guarded against.)

use std::collections::HashMap;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use burn::module::{Module, ParamId};
use burn::nn::LinearRecord;
use burn::optim::record::{AdaptorRecord, AdaptorRecordV1};
use burn::optim::{AdamConfig, AdaptiveMomentumState, Optimizer};
use burn::prelude::Backend;
use burn::record::{BinFileRecorder, FullPrecisionSettings, Recorder};
use serde::{Deserialize, Serialize};

use super::ddpm::Optim;
use super::dense::DenseDenoiser;
use super::model::DenoiserRecord;
use super::{
    Ddpm, Denoiser, DenoiserConfig, InferenceBackend, Normalizer, Schedule, TrainBackend, Trainer,
};

/// Version of the checkpoint layout, bumped when it changes incompatibly.
const FORMAT: u32 = 1;
const JSON_FILE: &str = "checkpoint.json";
/// File stems: the recorder appends `.bin` (and would replace anything after a dot).
const MODEL_STEM: &str = "model";
const OPTIM_STEM: &str = "optimizer";

/// A checkpoint that cannot be written or used; every variant names the file (or directory).
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// There is no checkpoint: the directory or its `checkpoint.json` does not exist (a fresh run
    /// starts here).
    #[error("{}: no checkpoint ({JSON_FILE} not found)", path.display())]
    Missing {
        /// The file or folder concerned.
        path: PathBuf,
    },
    /// Reading or writing failed.
    #[error("{}: {reason}", path.display())]
    Io {
        /// The file or folder concerned.
        path: PathBuf,
        /// The underlying I/O error (in the message, not a separate source, so that an error
        /// chain does not print it twice).
        reason: io::Error,
    },
    /// A file is missing, truncated or not what it should be.
    #[error("{}: corrupt checkpoint: {message}", path.display())]
    Corrupt {
        /// The file or folder concerned.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The weights or optimizer state do not fit the checkpoint's config.
    #[error("{}: does not match the checkpoint's config: {message}", path.display())]
    Mismatch {
        /// The file or folder concerned.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// The contents of `checkpoint.json`.
#[derive(Serialize, Deserialize)]
struct CheckpointFile {
    format: u32,
    config: DenoiserConfig,
    sample_normalizer: Normalizer,
    condition_normalizer: Normalizer,
    epoch: usize,
    model_digest: Digest,
    optimizer_digest: Digest,
    meta: serde_json::Value,
}

/// Size and FNV-1a 64 hash of a file's bytes: detects a truncated, damaged or swapped `.bin`
/// before burn parses it (burn accepts some truncations, e.g. of the last byte).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
struct Digest {
    bytes: u64,
    fnv1a64: String,
}

impl Digest {
    fn of(bytes: &[u8]) -> Digest {
        let hash = crate::seed::stable_hash_bytes(bytes);
        Digest {
            bytes: bytes.len() as u64,
            fnv1a64: format!("{hash:016x}"),
        }
    }

    /// The digest of the file just written to `path`, which is synced to disk.
    fn of_written(path: &Path) -> Result<Digest, CheckpointError> {
        let digest = Digest::of(&fs::read(path).map_err(|e| io_error(path, e))?);
        sync(path)?;
        Ok(digest)
    }

    /// Checks that `path` still has this digest.
    fn verify(&self, path: &Path) -> Result<(), CheckpointError> {
        let bytes = match fs::read(path) {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                return Err(corrupt(path, "file not found"));
            }
            Err(e) => return Err(io_error(path, e)),
        };
        let found = Digest::of(&bytes);
        if found != *self {
            return Err(corrupt(
                path,
                format!(
                    "{} bytes with hash {}, {JSON_FILE} expects {} bytes with hash {} \
                     (truncated, damaged or from another checkpoint)",
                    found.bytes, found.fnv1a64, self.bytes, self.fnv1a64
                ),
            ));
        }
        Ok(())
    }
}

/// Adam's state per parameter, as burn records it.
type OptimRecord = <Optim as Optimizer<Denoiser<TrainBackend>, TrainBackend>>::Record;

fn recorder() -> BinFileRecorder<FullPrecisionSettings> {
    BinFileRecorder::new()
}

impl Trainer {
    /// Writes the checkpoint to directory `dir` with the caller's `meta` (e.g. robot and length,
    /// checked by the caller on load). Atomic: everything is written to the sibling `.<name>.tmp`
    /// and synced, then the old checkpoint is moved to `.<name>.old`, the new one renamed into
    /// place and the old one removed; `load` falls back to `.<name>.old` if interrupted between the
    /// two renames, so an interruption never leaves a half checkpoint. (The dot-named siblings
    /// only exist during a save or after an interrupted one; the next save cleans them up.)
    pub fn save(&self, dir: &Path, meta: &serde_json::Value) -> Result<(), CheckpointError> {
        let (tmp, old) = (sibling(dir, "tmp")?, sibling(dir, "old")?);
        remove_dir_if_present(&tmp)?;
        fs::create_dir_all(&tmp).map_err(|e| io_error(&tmp, e))?;
        let rec = recorder();
        let model_file = tmp.join(MODEL_STEM).with_extension("bin");
        rec.record(self.model.clone().into_record(), tmp.join(MODEL_STEM))
            .map_err(|e| io_error(&model_file, io::Error::other(e.to_string())))?;
        let optim_file = tmp.join(OPTIM_STEM).with_extension("bin");
        Recorder::<TrainBackend>::record(&rec, self.optim.to_record(), tmp.join(OPTIM_STEM))
            .map_err(|e| io_error(&optim_file, io::Error::other(e.to_string())))?;
        let json_file = tmp.join(JSON_FILE);
        let contents = CheckpointFile {
            format: FORMAT,
            config: self.config.clone(),
            sample_normalizer: self.sample_normalizer.clone(),
            condition_normalizer: self.condition_normalizer.clone(),
            epoch: self.epoch,
            model_digest: Digest::of_written(&model_file)?,
            optimizer_digest: Digest::of_written(&optim_file)?,
            meta: meta.clone(),
        };
        let json = serde_json::to_string_pretty(&contents)
            .map_err(|e| io_error(&json_file, io::Error::other(e)))?;
        fs::write(&json_file, json).map_err(|e| io_error(&json_file, e))?;
        sync(&json_file)?;
        if dir.exists() {
            remove_dir_if_present(&old)?;
            fs::rename(dir, &old).map_err(|e| io_error(dir, e))?;
        }
        fs::rename(&tmp, dir).map_err(|e| io_error(dir, e))?;
        remove_dir_if_present(&old)
    }

    /// Resumes from the checkpoint in `dir` (model, Adam state, normalizers, epoch); returns it
    /// with the saved `meta`. Training on from here with the same rng gives bit-identical results
    /// to a run that was never interrupted.
    pub fn load(dir: &Path) -> Result<(Trainer, serde_json::Value), CheckpointError> {
        let (dir, file) = read_checkpoint(dir)?;
        let device = Default::default();
        let model = load_model::<TrainBackend>(&dir, &file, &device)?;
        let optim_file = dir.join(OPTIM_STEM).with_extension("bin");
        file.optimizer_digest.verify(&optim_file)?;
        let record: OptimRecord = recorder()
            .load(dir.join(OPTIM_STEM), &device)
            .map_err(|e| corrupt(&optim_file, e.to_string()))?;
        check_optimizer(&record, &model).map_err(|message| CheckpointError::Mismatch {
            path: optim_file,
            message,
        })?;
        let trainer = Trainer {
            model,
            optim: AdamConfig::new().init().load_record(record),
            schedule: Schedule::new(file.config.schedule, file.config.steps),
            config: file.config,
            sample_normalizer: file.sample_normalizer,
            condition_normalizer: file.condition_normalizer,
            epoch: file.epoch,
        };
        Ok((trainer, file.meta))
    }

    /// Goes on from the weights of the checkpoint in `dir` with a fresh Adam state, counting
    /// from `epoch`: how a shipped run (its best epoch's weights only, no optimizer state) is
    /// trained further. Returns it with the saved `meta`.
    pub fn load_weights(
        dir: &Path,
        epoch: usize,
    ) -> Result<(Trainer, serde_json::Value), CheckpointError> {
        let (dir, file) = read_checkpoint(dir)?;
        let model = load_model::<TrainBackend>(&dir, &file, &Default::default())?;
        let trainer = Trainer {
            model,
            optim: AdamConfig::new().init(),
            schedule: Schedule::new(file.config.schedule, file.config.steps),
            config: file.config,
            sample_normalizer: file.sample_normalizer,
            condition_normalizer: file.condition_normalizer,
            epoch,
        };
        Ok((trainer, file.meta))
    }
}

/// True when the checkpoint in `dir` holds an optimizer state (`Trainer::load` can resume it);
/// a shipped checkpoint has the weights only.
pub fn has_optimizer_state(dir: &Path) -> bool {
    dir.join(OPTIM_STEM).with_extension("bin").is_file()
}

impl Ddpm {
    /// The model of the checkpoint in `dir`, for sampling; returns it with the saved `meta`.
    pub fn load(dir: &Path) -> Result<(Ddpm, serde_json::Value), CheckpointError> {
        let (dir, file) = read_checkpoint(dir)?;
        let model = load_model::<InferenceBackend>(&dir, &file, &Default::default())?;
        let ddpm = Ddpm {
            network: DenseDenoiser::of(&model),
            schedule: Schedule::new(file.config.schedule, file.config.steps),
            config: file.config,
            sample_normalizer: file.sample_normalizer,
            condition_normalizer: file.condition_normalizer,
        };
        Ok((ddpm, file.meta))
    }
}

/// Reads and checks `checkpoint.json` of `dir` (or of `.<name>.old` when `dir` is gone after an
/// interrupted save); returns the directory used and its contents.
fn read_checkpoint(dir: &Path) -> Result<(PathBuf, CheckpointFile), CheckpointError> {
    let mut dir = dir.to_path_buf();
    if !dir.exists() {
        let old = sibling(&dir, "old")?;
        if old.join(JSON_FILE).is_file() {
            dir = old;
        }
    }
    let path = dir.join(JSON_FILE);
    let text = match fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(CheckpointError::Missing { path: dir });
        }
        Err(e) => return Err(io_error(&path, e)),
    };
    let file: CheckpointFile =
        serde_json::from_str(&text).map_err(|e| corrupt(&path, e.to_string()))?;
    if file.format != FORMAT {
        return Err(corrupt(
            &path,
            format!("format {}, this build reads {FORMAT}", file.format),
        ));
    }
    file.config
        .validate()
        .map_err(|e| corrupt(&path, e.to_string()))?;
    let normalizers = [
        (
            "sample_normalizer",
            &file.sample_normalizer,
            file.config.sample_dim,
        ),
        (
            "condition_normalizer",
            &file.condition_normalizer,
            file.config.condition_dim,
        ),
    ];
    for (name, normalizer, dim) in normalizers {
        if let Some(problem) = normalizer.problem(dim) {
            return Err(corrupt(&path, format!("{name}: {problem}")));
        }
    }
    Ok((dir, file))
}

/// Loads `model.bin` of `dir` after checking its digest and that its layers have exactly the
/// shapes of the config (burn would silently take other hidden sizes and panic on another depth).
fn load_model<B: Backend>(
    dir: &Path,
    file: &CheckpointFile,
    device: &B::Device,
) -> Result<Denoiser<B>, CheckpointError> {
    let config = &file.config;
    let path = dir.join(MODEL_STEM).with_extension("bin");
    file.model_digest.verify(&path)?;
    let record: DenoiserRecord<B> = recorder()
        .load(dir.join(MODEL_STEM), device)
        .map_err(|e| corrupt(&path, e.to_string()))?;
    check_layers(&record.layers, config).map_err(|message| CheckpointError::Mismatch {
        path: path.clone(),
        message,
    })?;
    Ok(config.init::<B>(device).load_record(record))
}

/// Compares the saved layers with `config.layer_shapes()`.
fn check_layers<B: Backend>(
    layers: &[LinearRecord<B>],
    config: &DenoiserConfig,
) -> Result<(), String> {
    let shapes = config.layer_shapes();
    if layers.len() != shapes.len() {
        return Err(format!(
            "{} linear layers, depth {} needs {}",
            layers.len(),
            config.depth,
            shapes.len()
        ));
    }
    for (i, (layer, &[d_in, d_out])) in layers.iter().zip(&shapes).enumerate() {
        let weight = layer.weight.dims();
        let bias = layer.bias.as_ref().map(|b| b.dims());
        if weight != [d_in, d_out] || bias != Some([d_out]) {
            return Err(format!(
                "layer {i}: weight {weight:?} and bias {bias:?}, expected [{d_in}, {d_out}] and [{d_out}]"
            ));
        }
    }
    Ok(())
}

/// Checks that the Adam state belongs to `model`: every entry is for one of its parameters and
/// its moments have that parameter's shape (a stray state would be ignored or break a step).
fn check_optimizer(record: &OptimRecord, model: &Denoiser<TrainBackend>) -> Result<(), String> {
    let mut shapes: HashMap<ParamId, Vec<usize>> = HashMap::new();
    for layer in &model.layers {
        shapes.insert(layer.weight.id, layer.weight.dims().to_vec());
        if let Some(bias) = &layer.bias {
            shapes.insert(bias.id, bias.dims().to_vec());
        }
    }
    for (id, state) in record.iter() {
        let Some(expected) = shapes.get(id) else {
            return Err(format!(
                "state for parameter {id}, which the model does not have"
            ));
        };
        let AdaptorRecord::V1(state) = state;
        let moments = match state {
            AdaptorRecordV1::Rank1(s) => moment_shapes(&s.momentum),
            AdaptorRecordV1::Rank2(s) => moment_shapes(&s.momentum),
            _ => return Err(format!("state of parameter {id} has an unexpected rank")),
        };
        if let Some(got) = moments.iter().find(|m| *m != expected) {
            return Err(format!(
                "state of parameter {id} has shape {got:?}, the parameter {expected:?}"
            ));
        }
    }
    Ok(())
}

/// The shapes of Adam's moment tensors for one parameter.
fn moment_shapes<B: Backend, const D: usize>(m: &AdaptiveMomentumState<B, D>) -> Vec<Vec<usize>> {
    let mut shapes = vec![m.moment_1.dims().to_vec(), m.moment_2.dims().to_vec()];
    shapes.extend(m.max_moment_2.as_ref().map(|t| t.dims().to_vec()));
    shapes
}

/// `.<name>.<suffix>` next to `dir`: the staging and backup directories of an atomic save.
fn sibling(dir: &Path, suffix: &str) -> Result<PathBuf, CheckpointError> {
    let name = dir.file_name().ok_or_else(|| {
        io_error(
            dir,
            io::Error::new(io::ErrorKind::InvalidInput, "not a directory name"),
        )
    })?;
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Ok(parent.join(format!(".{}.{suffix}", name.to_string_lossy())))
}

/// Flushes the file at `path` to disk, so that the rename that publishes it cannot overtake it.
fn sync(path: &Path) -> Result<(), CheckpointError> {
    fs::File::open(path)
        .and_then(|f| f.sync_all())
        .map_err(|e| io_error(path, e))
}

fn remove_dir_if_present(dir: &Path) -> Result<(), CheckpointError> {
    match fs::remove_dir_all(dir) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => Err(io_error(dir, e)),
        _ => Ok(()),
    }
}

fn io_error(path: &Path, source: io::Error) -> CheckpointError {
    CheckpointError::Io {
        path: path.to_path_buf(),
        reason: source,
    }
}

fn corrupt(path: &Path, message: impl Into<String>) -> CheckpointError {
    CheckpointError::Corrupt {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

#[cfg(test)]
mod tests {
    use std::error::Error;

    use serde_json::json;

    use super::*;
    use crate::diffusion::ddpm::tests::{toy_config, two_gaussians};
    use crate::seed::rng_for;

    /// A fresh, empty scratch directory for test `name`.
    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("dbtrain-diffusion-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    /// A toy trainer of the given shape after `epochs` epochs.
    fn trained(
        hidden: usize,
        depth: usize,
        epochs: u64,
        seed: u64,
    ) -> Result<Trainer, Box<dyn Error>> {
        let (samples, conditions) = two_gaussians(200, 9);
        let mut trainer = Trainer::new(toy_config(hidden, depth), &samples, &conditions, seed)?;
        for e in 0..epochs {
            trainer.train_epoch(&samples, &conditions, None, 32, 1e-3, &mut rng_for(3, e))?;
        }
        Ok(trainer)
    }

    fn queries() -> Vec<Vec<f32>> {
        (0..20).map(|i| vec![(i % 2) as f32]).collect()
    }

    #[test]
    fn round_trip_gives_identical_samples() -> Result<(), Box<dyn Error>> {
        let root = scratch("round-trip");
        let dir = root.join("len5");
        let trainer = trained(16, 2, 2, 1)?;
        let meta = json!({"robot": "unicycle1_v0", "length": 5});
        trainer.save(&dir, &meta)?;
        let before = trainer.inference().sample(&queries(), &mut rng_for(8, 0))?;
        let (ddpm, meta_back) = Ddpm::load(&dir)?;
        assert_eq!(meta_back, meta);
        assert_eq!(ddpm.config(), trainer.config());
        assert_eq!(ddpm.sample(&queries(), &mut rng_for(8, 0))?, before);
        let (resumed, _) = Trainer::load(&dir)?;
        assert_eq!(resumed.epoch(), 2);
        assert_eq!(
            resumed.inference().sample(&queries(), &mut rng_for(8, 0))?,
            before
        );
        // Nothing but the checkpoint is left behind.
        let mut names: Vec<String> = fs::read_dir(&root)?
            .map(|e| e.map(|e| e.file_name().to_string_lossy().into_owned()))
            .collect::<Result<_, _>>()?;
        names.sort();
        assert_eq!(names, ["len5"]);
        fs::remove_dir_all(&root)?;
        Ok(())
    }

    #[test]
    fn resume_repeats_the_uninterrupted_run() -> Result<(), Box<dyn Error>> {
        let dir = scratch("resume");
        let (samples, conditions) = two_gaussians(200, 9);
        let mut straight = trained(16, 2, 1, 4)?;
        straight.save(&dir, &json!(null))?;
        let mut later = Vec::new();
        for e in 1..3 {
            later.push(straight.train_epoch(
                &samples,
                &conditions,
                None,
                32,
                1e-3,
                &mut rng_for(3, e),
            )?);
        }
        let (mut resumed, _) = Trainer::load(&dir)?;
        assert_eq!(resumed.epoch(), 1);
        for (e, want) in (1..3).zip(&later) {
            let loss =
                resumed.train_epoch(&samples, &conditions, None, 32, 1e-3, &mut rng_for(3, e))?;
            assert_eq!(loss.to_bits(), want.to_bits(), "epoch {e}");
        }
        assert_eq!(
            resumed.inference().sample(&queries(), &mut rng_for(8, 1))?,
            straight
                .inference()
                .sample(&queries(), &mut rng_for(8, 1))?
        );
        // Saving over an existing checkpoint replaces it.
        resumed.save(&dir, &json!("second"))?;
        let (again, meta) = Trainer::load(&dir)?;
        assert_eq!((again.epoch(), meta), (3, json!("second")));
        fs::remove_dir_all(&dir)?;
        Ok(())
    }

    #[test]
    fn interrupted_swap_falls_back_to_the_old_checkpoint() -> Result<(), Box<dyn Error>> {
        let root = scratch("swap");
        let dir = root.join("ckpt");
        trained(8, 1, 1, 2)?.save(&dir, &json!(1))?;
        // As if killed between "old checkpoint aside" and "new one in place".
        fs::rename(&dir, root.join(".ckpt.old"))?;
        fs::create_dir_all(root.join(".ckpt.tmp"))?;
        let (_, meta) = Ddpm::load(&dir)?;
        assert_eq!(meta, json!(1));
        let trainer = trained(8, 1, 2, 2)?;
        trainer.save(&dir, &json!(2))?;
        assert_eq!(Trainer::load(&dir)?.1, json!(2));
        assert!(!root.join(".ckpt.old").exists() && !root.join(".ckpt.tmp").exists());
        fs::remove_dir_all(&root)?;
        Ok(())
    }

    /// Edits `checkpoint.json` of `dir`.
    fn edit_json(
        dir: &Path,
        edit: impl FnOnce(&mut serde_json::Value),
    ) -> Result<(), Box<dyn Error>> {
        let path = dir.join(JSON_FILE);
        let mut value: serde_json::Value = serde_json::from_str(&fs::read_to_string(&path)?)?;
        edit(&mut value);
        fs::write(&path, serde_json::to_string(&value)?)?;
        Ok(())
    }

    /// Records the current `.bin` files' digests in `checkpoint.json`, so that a swapped or cut
    /// file reaches the checks behind the digest.
    fn rehash(dir: &Path) -> Result<(), Box<dyn Error>> {
        let model = serde_json::to_value(Digest::of(&fs::read(dir.join("model.bin"))?))?;
        let optim = serde_json::to_value(Digest::of(&fs::read(dir.join("optimizer.bin"))?))?;
        edit_json(dir, |v| {
            v["model_digest"] = model;
            v["optimizer_digest"] = optim;
        })
    }

    /// Both loaders fail on `dir` with an error naming `file`; returns Ddpm's error.
    fn both_fail(dir: &Path, file: &str) -> Result<CheckpointError, String> {
        let trainer = Trainer::load(dir).err();
        let ddpm = Ddpm::load(dir).err();
        for err in [&trainer, &ddpm] {
            let message = err.as_ref().map(|e| e.to_string()).unwrap_or_default();
            if !message.contains(file) {
                return Err(format!(
                    "{}: want an error about {file}, got {message:?}",
                    dir.display()
                ));
            }
        }
        ddpm.ok_or_else(|| format!("{}: loaded", dir.display()))
    }

    #[test]
    fn bad_checkpoints_are_errors() -> Result<(), Box<dyn Error>> {
        let root = scratch("bad");
        let good = root.join("good");
        trained(16, 2, 1, 5)?.save(&good, &json!({}))?;
        let fresh = |name: &str| -> Result<PathBuf, Box<dyn Error>> {
            let dir = root.join(name);
            fs::create_dir_all(&dir)?;
            for f in [JSON_FILE, "model.bin", "optimizer.bin"] {
                fs::copy(good.join(f), dir.join(f))?;
            }
            Ok(dir)
        };
        let is_corrupt = |e: &CheckpointError| matches!(e, CheckpointError::Corrupt { .. });
        let is_mismatch = |e: &CheckpointError| matches!(e, CheckpointError::Mismatch { .. });

        let nope = root.join("nope");
        assert!(matches!(
            Ddpm::load(&nope),
            Err(CheckpointError::Missing { .. })
        ));
        assert!(matches!(
            Trainer::load(&nope),
            Err(CheckpointError::Missing { .. })
        ));

        // checkpoint.json: garbage, other format, unusable config or normalizer.
        let dir = fresh("garbage-json")?;
        fs::write(dir.join(JSON_FILE), "{ not json")?;
        assert!(is_corrupt(&both_fail(&dir, JSON_FILE)?));
        type Edit = fn(&mut serde_json::Value);
        let edits: [(&str, Edit); 3] = [
            ("format", |v| v["format"] = json!(99)),
            ("normalizer", |v| {
                v["sample_normalizer"]["std"] = json!([1.0])
            }),
            ("bad-config", |v| v["config"]["time_embedding"] = json!(3)),
        ];
        for (name, edit) in edits {
            let dir = fresh(name)?;
            edit_json(&dir, edit)?;
            assert!(is_corrupt(&both_fail(&dir, JSON_FILE)?), "{name}");
        }

        // model.bin: missing, truncated, garbage; with the digest fixed up, burn's own parse errors.
        let dir = fresh("no-model")?;
        fs::remove_file(dir.join("model.bin"))?;
        assert!(is_corrupt(&both_fail(&dir, "model.bin")?));
        let bytes = fs::read(good.join("model.bin"))?;
        for cut in [0, 10, bytes.len() / 2, bytes.len() - 1] {
            let dir = fresh(&format!("truncated-model-{cut}"))?;
            fs::write(dir.join("model.bin"), &bytes[..cut])?;
            assert!(is_corrupt(&both_fail(&dir, "model.bin")?));
            if cut < bytes.len() - 1 {
                rehash(&dir)?;
                assert!(is_corrupt(&both_fail(&dir, "model.bin")?), "cut {cut}");
            }
        }
        let dir = fresh("garbage-model")?;
        fs::write(dir.join("model.bin"), vec![0xff; bytes.len()])?;
        assert!(is_corrupt(&both_fail(&dir, "model.bin")?));
        rehash(&dir)?;
        assert!(is_corrupt(&both_fail(&dir, "model.bin")?));

        // The weights have another shape than the config says (burn alone would take another
        // width silently and panic on another depth): weights of another checkpoint, and a
        // config edited to another shape.
        for (name, hidden, depth) in [("wider", 32, 2), ("deeper", 16, 3), ("shallower", 16, 1)] {
            let other = root.join(format!("other-{name}"));
            trained(hidden, depth, 1, 5)?.save(&other, &json!({}))?;
            let dir = fresh(name)?;
            fs::copy(other.join("model.bin"), dir.join("model.bin"))?;
            assert!(is_corrupt(&both_fail(&dir, "model.bin")?), "{name}");
            rehash(&dir)?;
            assert!(is_mismatch(&both_fail(&dir, "model.bin")?), "{name}");
            let dir = fresh(&format!("{name}-config"))?;
            edit_json(&dir, |v| {
                v["config"]["hidden"] = json!(hidden);
                v["config"]["depth"] = json!(depth);
            })?;
            assert!(is_mismatch(&both_fail(&dir, "model.bin")?), "{name}");
        }

        // optimizer.bin is needed to resume only.
        let optim_bytes = fs::read(good.join("optimizer.bin"))?;
        let dir = fresh("truncated-optim")?;
        fs::write(
            dir.join("optimizer.bin"),
            &optim_bytes[..optim_bytes.len() / 2],
        )?;
        let message = |r: Result<(Trainer, serde_json::Value), CheckpointError>| {
            r.err().map(|e| e.to_string()).unwrap_or_default()
        };
        assert!(message(Trainer::load(&dir)).contains("optimizer.bin"));
        assert!(Ddpm::load(&dir).is_ok());
        rehash(&dir)?;
        assert!(message(Trainer::load(&dir)).contains("optimizer.bin"));
        // Adam state of another model of the same shape (other parameter ids).
        let other = root.join("other-same-shape");
        trained(16, 2, 1, 6)?.save(&other, &json!({}))?;
        let dir = fresh("foreign-optim")?;
        fs::copy(other.join("optimizer.bin"), dir.join("optimizer.bin"))?;
        assert!(matches!(
            Trainer::load(&dir),
            Err(CheckpointError::Corrupt { .. })
        ));
        rehash(&dir)?;
        assert!(matches!(
            Trainer::load(&dir),
            Err(CheckpointError::Mismatch { .. })
        ));

        assert!(Trainer::load(&good).is_ok() && Ddpm::load(&good).is_ok());
        fs::remove_dir_all(&root)?;
        Ok(())
    }
}
