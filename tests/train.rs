//! Training end to end on the tiny dataset: checkpoints, metrics, resume, the diffusion source
//! (exact, canonical primitives), `plan --model`, and clear errors for mismatched checkpoints.

mod common;

use common::{dbtrain, repo, scratch};
use dbtrain::dataset::{DatasetConfig, Shard};
use dbtrain::learn::{ModelSet, TrainConfig, checkpoint_dir, checkpoint_epochs, train};
use dbtrain::problem::Problem;
use dbtrain::robot::robot_by_name;
use polars::prelude::*;

fn losses(run: &std::path::Path) -> Vec<f64> {
    let frame = ParquetReader::new(std::fs::File::open(run.join("metrics.parquet")).unwrap())
        .finish()
        .unwrap();
    frame
        .column("loss")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect()
}

/// The tiny dataset built in `dir/dataset` and the tiny training config that reads it.
fn tiny_dataset_and_config(dir: &std::path::Path) -> (std::path::PathBuf, TrainConfig) {
    let dataset_dir = dir.join("dataset");
    let dataset = DatasetConfig::load(&repo("configs/dataset/tiny.toml")).unwrap();
    dbtrain::dataset::run(&dataset, &dataset_dir, Shard::ALL, false).unwrap();
    let mut config = TrainConfig::load(&repo("configs/train/tiny.toml")).unwrap();
    config.dataset = dataset_dir.clone();
    config.dataset_config = None;
    (dataset_dir, config)
}

#[test]
fn tiny_training_checkpoints_resumes_and_feeds_the_planner() {
    let dir = scratch("train");
    let (dataset_dir, config) = tiny_dataset_and_config(&dir);

    // 20 epochs at once, and 10 + 10 with a resume in between: the same losses, bit for bit.
    let whole = dir.join("whole");
    let summary = train(&config, &whole, false).unwrap();
    assert_eq!(summary.epochs, 20);
    assert!(summary.best.is_some() && summary.samples_per_s > 0.0);
    for file in [
        "metrics.parquet",
        "training.svg",
        "state.json",
        "baseline.json",
        "config.toml",
    ] {
        assert!(whole.join(file).exists(), "{file}");
    }
    let svg = std::fs::read_to_string(whole.join("training.svg")).unwrap();
    assert!(
        svg.contains("<svg") && svg.contains("polyline"),
        "a real plot"
    );
    let halves = dir.join("halves");
    let mut short = config.clone();
    short.training.epochs = 10;
    assert_eq!(train(&short, &halves, false).unwrap().epochs, 10);
    let snapshot = dir.join("snapshot");
    copy_dir(&halves, &snapshot);
    assert_eq!(train(&config, &halves, false).unwrap().epochs, 20);
    let (a, b) = (losses(&whole), losses(&halves));
    assert_eq!(a.len(), 20 * config.lengths.len());
    assert_eq!(a, b, "resumed training repeats the uninterrupted one");
    // Interrupted after saving a block's checkpoints but before its progress file: the
    // uncommitted checkpoints are dropped and the block is trained again, identically.
    for &length in &config.lengths {
        copy_dir(
            &checkpoint_dir(&halves, length, 20),
            &checkpoint_dir(&snapshot, length, 20),
        );
    }
    assert_eq!(train(&config, &snapshot, false).unwrap().epochs, 20);
    assert_eq!(losses(&snapshot), a, "an uncommitted block is redone");
    let (last, best) = checkpoint_epochs(&snapshot).unwrap();
    let mut kept: Vec<String> = std::fs::read_dir(snapshot.join("length_05"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    kept.sort();
    let mut expected = vec![
        format!("epoch_{last:05}"),
        format!("epoch_{:05}", best.unwrap()),
    ];
    expected.sort();
    expected.dedup();
    assert_eq!(
        kept, expected,
        "only the last and the best checkpoints are kept"
    );
    let mut other = config.clone();
    other.model.hidden = 32;
    let error = train(&other, &whole, false).unwrap_err().to_string();
    assert!(error.contains("different config"), "{error}");

    // The source: exact, canonical, within bounds; the same seed gives the same primitives.
    let robot: std::sync::Arc<dyn dbtrain::robot::Robot> =
        robot_by_name("unicycle1_v0").unwrap().into();
    let models = ModelSet::load(&whole, robot.clone()).unwrap();
    let problem = Problem::load(&dataset_dir.join("instances/0000.yaml")).unwrap();
    let source = models.source(&problem, 100, 3);
    assert!(
        source.len() >= 400,
        "most of 5 x 100 samples decode: {}",
        source.len()
    );
    let mut first = source;
    use dbtrain::planner::PrimitiveSource;
    let primitives = first.primitives(0, 500, f64::INFINITY);
    // Every prefix (what iteration i takes) mixes the lengths by their shares of the cache.
    let share = |ps: &[dbtrain::primitive::Primitive], length: usize| {
        ps.iter().filter(|p| p.len() == length).count() as f64
    };
    for length in [5, 10, 15, 20] {
        let expected = 100.0 * share(&primitives, length) / primitives.len() as f64;
        let found = share(&primitives[..100], length);
        assert!(
            (found - expected).abs() <= 2.0,
            "length {length}: {found} of the first 100, expected {expected:.1}"
        );
    }
    for p in &primitives {
        assert_eq!((p.start()[0], p.start()[1]), (0.0, 0.0));
        assert!(p.dynamics_error(robot.as_ref()) <= 1e-12);
        for k in 0..p.len() {
            assert_eq!(robot.control_violation(p.action(k)), 0.0);
        }
    }
    let again = models
        .source(&problem, 100, 3)
        .primitives(0, 500, f64::INFINITY);
    assert!(primitives == again, "same seed, same samples");
    // The lengths sample in parallel: one thread gives the same primitives.
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| {
            models
                .source(&problem, 100, 3)
                .primitives(0, 500, f64::INFINITY)
        });
    assert!(primitives == one_thread, "the same samples on one thread");
    // An iteration that needs more than was sampled before the loop samples the rest then,
    // keeping what earlier iterations saw as its prefix.
    let mut lazy = models.source(&problem, 100, 3);
    let before = lazy.len();
    let more = lazy.primitives(3, before + 200, f64::INFINITY);
    assert!(
        more.len() >= before + 150,
        "{} after asking for {}",
        more.len(),
        before + 200
    );
    assert!(
        more[..before] == primitives[..before],
        "the earlier ones first"
    );
    assert_eq!(
        lazy.preparation_s(),
        lazy.inference_s,
        "only the first batch is preparation"
    );
    // With no time left, nothing more is sampled: the loop must not run past its limit.
    let mut late = models.source(&problem, 100, 3);
    let held = late.len();
    assert_eq!(late.primitives(3, held + 200, 0.0).len(), held);

    // Mismatched checkpoints: another robot, another length, a truncated file.
    let car: std::sync::Arc<dyn dbtrain::robot::Robot> = robot_by_name("car1_v0").unwrap().into();
    let error = ModelSet::load(&whole, car).err().unwrap().to_string();
    assert!(error.contains("car1_v0"), "{error}");
    let swapped = dir.join("swapped");
    copy_dir(&whole, &swapped);
    let best = checkpoint_epochs(&whole).unwrap().1.unwrap();
    std::fs::remove_dir_all(checkpoint_dir(&swapped, 10, best)).unwrap();
    copy_dir(
        &checkpoint_dir(&whole, 5, best),
        &checkpoint_dir(&swapped, 10, best),
    );
    let error = format!(
        "{:#}",
        ModelSet::load(&swapped, robot.clone()).err().unwrap()
    );
    assert!(error.contains("length 5"), "{error}");
    let broken = dir.join("broken");
    copy_dir(&whole, &broken);
    let weights = checkpoint_dir(&broken, 5, best).join("model.bin");
    let bytes = std::fs::read(&weights).unwrap();
    std::fs::write(&weights, &bytes[..bytes.len() / 2]).unwrap();
    let error = format!(
        "{:#}",
        ModelSet::load(&broken, robot.clone()).err().unwrap()
    );
    assert!(error.contains("model.bin"), "{error}");

    // plan --model: primitives from the models, a checked solution, no panic.
    let out = dir.join("solution.yaml");
    let problem_path = dataset_dir.join("instances/0000.yaml");
    let plan_with_model = |extra: &[&str]| {
        let mut args = vec![
            "plan",
            "--problem",
            problem_path.to_str().unwrap(),
            "--model",
            whole.to_str().unwrap(),
            "--time-limit",
            "600",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        dbtrain(&args)
    };
    let output = plan_with_model(&["--max-iterations", "2"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("sampled"), "{stderr}");
    if output.status.success() {
        let check = dbtrain(&[
            "check",
            "--problem",
            problem_path.to_str().unwrap(),
            "--solution",
            out.to_str().unwrap(),
        ]);
        assert!(
            check.status.success(),
            "{}",
            String::from_utf8_lossy(&check.stdout)
        );
    } else {
        assert_eq!(output.status.code(), Some(1), "{stderr}");
    }
    // Strided sampling of the same models plans too; fewer than 2 steps is a clear error.
    let output = plan_with_model(&["--max-iterations", "1", "--sampling-steps", "5"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("sampled"), "{stderr}");
    assert!(matches!(output.status.code(), Some(0 | 1)), "{stderr}");
    let output = plan_with_model(&["--max-iterations", "1", "--sampling-steps", "1"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--sampling-steps"), "{stderr}");
    // Fewer samples before the loop than the run's config asks for; 0 is a clear error.
    let sampled = |output: &std::process::Output| -> usize {
        let stderr = String::from_utf8_lossy(&output.stderr);
        let words: Vec<&str> = stderr.split_whitespace().collect();
        let at = words
            .iter()
            .position(|w| *w == "sampled")
            .expect("a sampling line");
        words[at + 1].parse().expect("a count")
    };
    let run_default = plan_with_model(&["--max-iterations", "1"]);
    let output = plan_with_model(&["--max-iterations", "1", "--cache-factor", "1"]);
    assert!(matches!(output.status.code(), Some(0 | 1)));
    assert!(
        sampled(&output) < sampled(&run_default),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let output = plan_with_model(&["--max-iterations", "1", "--cache-factor", "0"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--cache-factor"), "{stderr}");
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

#[test]
fn bad_train_configs_name_the_field() {
    let dir = scratch("train-bad");
    let text = std::fs::read_to_string(repo("configs/train/tiny.toml")).unwrap();
    let cases = [
        (
            text.replace("robot = \"unicycle1_v0\"", "robot = \"rocket\""),
            "robot",
        ),
        (
            text.replace("lengths = [5, 10, 15, 20]", "lengths = []"),
            "lengths",
        ),
        (text.replace("epochs = 20", "epochs = 0"), "training"),
        (
            text.replace("learning_rate = 2e-3", "learning_rate = -1.0"),
            "learning_rate",
        ),
        (
            text.replace("hidden = 64", "hidden = 64\nwidth = 3"),
            "width",
        ),
        (
            text.replace("epochs = 20", "epochs = 20\nmax_rows = 0"),
            "training.max_rows",
        ),
        (
            text.replace("library_size = 300", "library_size = 0"),
            "library_size must be at least 1",
        ),
        (
            text.replace("cache_factor = 5", "cache_factor = 5\nsteps = 21"),
            "sampling.steps",
        ),
    ];
    common::assert_configs_rejected("train", &dir, &cases);
    // A dataset folder that does not exist, with no dataset config to build it from.
    let path = dir.join("nodata.toml");
    std::fs::write(
        &path,
        text.replace("data/datasets/tiny", "/nonexistent/ds")
            .replace("dataset_config = \"configs/dataset/tiny.toml\"\n", ""),
    )
    .unwrap();
    let output = dbtrain(&[
        "train",
        "--config",
        path.to_str().unwrap(),
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("/nonexistent/ds"), "{stderr}");
}

#[test]
fn every_shipped_train_config_loads() {
    for name in [
        "unicycle1_v0",
        "unicycle2_v0",
        "car1_v0",
        "unicycle1_v0_medium",
        "car1_v0_medium",
        "tiny",
    ] {
        let config = TrainConfig::load(&repo(&format!("configs/train/{name}.toml")))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            config.dataset_config.is_some(),
            "{name}: builds its dataset"
        );
    }
}

#[test]
fn a_shipped_run_plans_and_trains_on_from_its_best_weights() {
    let dir = scratch("train_ship");
    let (dataset_dir, config) = tiny_dataset_and_config(&dir);
    let run = dir.join("run");
    train(&config, &run, false).unwrap();
    let (last, best) = checkpoint_epochs(&run).unwrap();
    let best = best.unwrap();

    let shipped = dir.join("shipped");
    let bytes = dbtrain::learn::ship(&run, &shipped).unwrap();
    assert!(bytes > 0);
    let error = dbtrain::learn::ship(&run, &shipped)
        .unwrap_err()
        .to_string();
    assert!(error.contains("exists"), "{error}");
    for &length in &config.lengths {
        let dir = checkpoint_dir(&shipped, length, best);
        assert!(dir.join("model.bin").is_file() && dir.join("checkpoint.json").is_file());
        assert!(!dir.join("optimizer.bin").exists(), "no optimizer state");
        if last != best {
            assert!(
                !checkpoint_dir(&shipped, length, last).exists(),
                "best epoch only"
            );
        }
    }
    for file in [
        "config.toml",
        "state.json",
        "metrics.parquet",
        "training.svg",
    ] {
        assert!(shipped.join(file).is_file(), "{file}");
    }
    // It plans: `plan --model` on the shipped folder samples and plans; what it reports as
    // solved passes `check` (the tiny models may find nothing: exit 1, never an error).
    let robot: std::sync::Arc<dyn dbtrain::robot::Robot> =
        robot_by_name("unicycle1_v0").unwrap().into();
    ModelSet::load(&shipped, robot).unwrap();
    let problem = dataset_dir.join("instances/0000.yaml");
    let out = dir.join("plan.yaml");
    let (problem, out) = (problem.to_str().unwrap(), out.to_str().unwrap());
    let plan = dbtrain(&[
        "plan",
        "--max-iterations",
        "2",
        "--time-limit",
        "600",
        "--model",
        shipped.to_str().unwrap(),
        "--problem",
        problem,
        "--out",
        out,
    ]);
    let stderr = String::from_utf8_lossy(&plan.stderr);
    assert!(stderr.contains("sampled"), "{stderr}");
    if plan.status.success() {
        let check = dbtrain(&["check", "--problem", problem, "--solution", out]);
        assert!(
            check.status.success(),
            "{}",
            String::from_utf8_lossy(&check.stdout)
        );
    } else {
        assert_eq!(plan.status.code(), Some(1), "{stderr}");
    }

    // The same config again: nothing to train, not even the dataset is read.
    let mut elsewhere = config.clone();
    elsewhere.dataset = dir.join("no dataset here");
    let again = train(&elsewhere, &shipped, false);
    assert!(
        again.is_err(),
        "a different dataset path is a different config"
    );
    let again = train(&config, &shipped, false).unwrap();
    assert_eq!(again.epochs, last);
    // A shipped run whose best epoch is also its last (whichever this training gave).
    let best_is_last = dir.join("best_is_last");
    copy_dir(&shipped, &best_is_last);
    let state_path = best_is_last.join("state.json");
    let mut state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&state_path).unwrap()).unwrap();
    state["epoch"] = serde_json::json!(best);
    let metrics = state["metrics"].as_array().unwrap().clone();
    state["metrics"] = metrics
        .into_iter()
        .filter(|m| m["epoch"].as_u64().unwrap() <= best as u64)
        .collect();
    std::fs::write(&state_path, state.to_string()).unwrap();
    // More epochs: both go on from the best epoch's weights.
    for (run, from) in [(&shipped, last), (&best_is_last, best)] {
        let mut longer = config.clone();
        longer.training.epochs = from + 10;
        let extended = train(&longer, run, false).unwrap();
        assert_eq!(extended.epochs, from + 10);
        assert_eq!(checkpoint_epochs(run).unwrap().0, from + 10);
    }
}

/// A JSON file of a run folder (state.json, baseline.json), parsed.
fn read_json(run: &std::path::Path, file: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(run.join(file)).unwrap()).unwrap()
}

#[test]
fn a_resumed_run_whose_validation_set_changed_rescores_its_best_epoch() {
    // After an upgrade that changes the planner defaults, the cached baseline no longer matches
    // the validation set: resuming reruns the baseline and scores the kept best epoch again
    // against it, instead of refusing to go on (or comparing later epochs with a stale score).
    let dir = scratch("train_rescore");
    let (_, config) = tiny_dataset_and_config(&dir);
    let run = dir.join("run");
    train(&config, &run, false).unwrap();
    let untouched = dir.join("untouched");
    copy_dir(&run, &untouched);
    // What a changed validation set looks like: another key, and scores from the old one.
    let mut stale = read_json(&run, "baseline.json");
    stale["key"] = serde_json::json!(stale["key"].as_u64().unwrap() ^ 1);
    std::fs::write(run.join("baseline.json"), stale.to_string()).unwrap();
    let mut state = read_json(&run, "state.json");
    state["best_score"] = serde_json::json!(100.0);
    state["baseline_score"] = serde_json::json!(100.0);
    std::fs::write(run.join("state.json"), state.to_string()).unwrap();

    let mut longer = config.clone();
    longer.training.epochs = config.training.epochs + 10;
    for run in [&run, &untouched] {
        let summary = train(&longer, run, false).unwrap();
        assert_eq!(summary.epochs, config.training.epochs + 10);
    }
    // The same models on the same validation set score what they scored when trained (the
    // score counts work, not wall time): the rescored run goes on exactly as the untouched one.
    assert_eq!(
        read_json(&run, "baseline.json")["key"],
        read_json(&untouched, "baseline.json")["key"],
        "the baseline ran again on the validation set"
    );
    let (rescored, reference) = (
        read_json(&run, "state.json"),
        read_json(&untouched, "state.json"),
    );
    for field in ["baseline_score", "best_score", "best_epoch"] {
        assert_eq!(rescored[field], reference[field], "{field}");
    }
}

#[test]
fn a_resumed_run_with_another_cache_factor_rescores_its_best_epoch() {
    // The score depends on how many primitives are sampled before the loop: a run resumed with
    // another `[sampling] cache_factor` scores its kept best epoch again under it, and one
    // resumed with the same keeps the best score it has.
    let dir = scratch("train_cache_factor");
    let (_, config) = tiny_dataset_and_config(&dir);
    let run = dir.join("run");
    train(&config, &run, false).unwrap();
    let state_path = run.join("state.json");
    let read_state = || read_json(&run, "state.json");
    // An unbeatable stale score, and a state from before the factor was recorded.
    let mut state = read_state();
    state["best_score"] = serde_json::json!(100.0);
    state.as_object_mut().unwrap().remove("best_cache_factor");
    std::fs::write(&state_path, state.to_string()).unwrap();

    let mut longer = config.clone();
    longer.training.epochs = config.training.epochs + 2;
    train(&longer, &run, false).unwrap();
    assert_eq!(read_state()["best_score"], serde_json::json!(100.0));
    assert_eq!(
        read_state()["best_cache_factor"],
        serde_json::json!(config.sampling.cache_factor)
    );

    let mut resampled = longer.clone();
    resampled.training.epochs += 2;
    resampled.sampling.cache_factor = config.sampling.cache_factor + 1;
    let summary = train(&resampled, &run, false).unwrap();
    assert_eq!(summary.epochs, resampled.training.epochs);
    let state = read_state();
    let best = state["best_score"].as_f64().unwrap();
    assert!(best < 100.0, "rescored: {best}");
    assert_eq!(
        state["best_cache_factor"],
        serde_json::json!(resampled.sampling.cache_factor)
    );
}
