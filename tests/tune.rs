//! `dbtrain tune` end to end on the tiny data: successive halving over three trials, a shared
//! baseline, the report, results and best config, resume, a diverging trial that fails alone,
//! and clear config errors.

mod common;

use common::{dbtrain, repo, scratch};
use dbtrain::dataset::{DatasetConfig, Shard};
use dbtrain::learn::{TrainConfig, checkpoint_epochs};

/// A tune config in `dir` around the tiny training config on a freshly built tiny dataset, with
/// the tiny tune config's text changed by `edit`.
fn tiny_tune(dir: &std::path::Path, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let dataset_dir = dir.join("dataset");
    let dataset = DatasetConfig::load(&repo("configs/dataset/tiny.toml")).unwrap();
    dbtrain::dataset::run(&dataset, &dataset_dir, Shard::ALL, false).unwrap();
    let base = std::fs::read_to_string(repo("configs/train/tiny.toml"))
        .unwrap()
        .replace(
            "dataset = \"data/datasets/tiny\"",
            &format!("dataset = {:?}", dataset_dir.to_str().unwrap()),
        )
        .replace("dataset_config = \"configs/dataset/tiny.toml\"\n", "");
    std::fs::write(dir.join("base.toml"), base).unwrap();
    let tune = std::fs::read_to_string(repo("configs/tune/tiny.toml"))
        .unwrap()
        .replace(
            "configs/train/tiny.toml",
            dir.join("base.toml").to_str().unwrap(),
        );
    let config = dir.join("tiny.toml");
    std::fs::write(&config, edit(tune)).unwrap();
    config
}

#[test]
fn tune_halves_trains_the_winner_longest_and_resumes() {
    let dir = scratch("tune");
    let config = tiny_tune(&dir, |text| text);
    let out = dir.join("out");
    let args = [
        "tune",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];

    let first = dbtrain(&args);
    let stderr = String::from_utf8_lossy(&first.stderr);
    assert!(first.status.success(), "{stderr}");
    assert!(
        stderr.contains("4 trial×rung trainings now (4 results in all)"),
        "{stderr}"
    );
    let stdout = String::from_utf8_lossy(&first.stdout);
    assert!(
        stdout.contains("(best) |") && stdout.contains("score @ 6"),
        "{stdout}"
    );

    // The winner went on to the last rung; its config is best.toml.
    let best = TrainConfig::load(&out.join("best.toml")).unwrap();
    assert_eq!(best.training.epochs, 6);
    let trained: Vec<usize> = (0..3)
        .map(|t| {
            checkpoint_epochs(&out.join(format!("trials/trial_{t:02}")))
                .unwrap()
                .0
        })
        .collect();
    let mut sorted = trained.clone();
    sorted.sort_unstable();
    assert_eq!(
        sorted,
        vec![2, 2, 6],
        "one trial of three goes on: {trained:?}"
    );
    // One baseline for all trials.
    let shared = std::fs::read(out.join("baseline.json")).unwrap();
    for t in 0..3 {
        let own = std::fs::read(out.join(format!("trials/trial_{t:02}/baseline.json"))).unwrap();
        assert!(
            own == shared,
            "trial {t} scored against the shared baseline"
        );
    }
    assert!(out.join("results.parquet").exists() && out.join("report.md").exists());

    // A rerun finds everything done.
    let again = dbtrain(&args);
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success(), "{stderr}");
    assert!(
        stderr.contains("0 trial×rung trainings now (4 results in all)"),
        "{stderr}"
    );
}

#[test]
fn a_diverging_trial_counts_as_failed_and_the_tune_goes_on() {
    let dir = scratch("tune_diverge");
    let config = tiny_tune(&dir, |text| {
        text.replace("trials = 3", "trials = 2")
            .replace("eta = 3", "eta = 2")
            .replace("max_epochs = 6", "max_epochs = 4")
            .replace("hidden = [32, 64]", "hidden = [32]")
            .replace(
                "learning_rate = [1e-3, 3e-3]",
                "learning_rate = [1e-3, 1e30]",
            )
    });
    let out = dir.join("out");
    let output = dbtrain(&[
        "tune",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(stderr.contains("diverged"), "{stderr}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("diverged"), "{report}");
    let best = TrainConfig::load(&out.join("best.toml")).unwrap();
    assert_eq!(
        best.training.learning_rate, 1e-3,
        "the diverged trial is last"
    );
}

#[test]
fn bad_tune_configs_name_the_field() {
    let dir = scratch("tune_bad");
    let base = repo("configs/train/tiny.toml");
    let base = base.to_str().unwrap();
    let cases = vec![
        ("base = 'nowhere.toml'\n".to_string(), "base"),
        (format!("base = '{base}'\neta = 1\n"), "eta"),
        (format!("base = '{base}'\ntrials = 0\n"), "trials"),
        (
            format!("base = '{base}'\n[space]\ndepth = [0]\nsteps = [0]\n"),
            "space.steps",
        ),
        (format!("base = '{base}'\n[space]\nsize = [1]\n"), "size"),
    ];
    common::assert_configs_rejected("tune", &dir, &cases);
}

#[test]
fn shipped_tune_configs_load() {
    for entry in std::fs::read_dir(repo("configs/tune")).unwrap() {
        let path = entry.unwrap().path();
        let config = dbtrain::tune::TuneConfig::load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert!(config.rungs().len() >= 2, "{}", path.display());
    }
}

#[test]
fn trials_trained_side_by_side_score_as_one_after_another() {
    // The scores are in work units, so training a rung's trials two at a time must give the
    // same table as training them one by one.
    let tables: Vec<Vec<String>> = [1, 2]
        .iter()
        .map(|jobs| {
            let dir = scratch(&format!("tune_jobs_{jobs}"));
            let config = tiny_tune(&dir, |text| format!("jobs = {jobs}\n{text}"));
            let out = dir.join("out");
            let run = dbtrain(&[
                "tune",
                "--config",
                config.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ]);
            assert!(
                run.status.success(),
                "{}",
                String::from_utf8_lossy(&run.stderr)
            );
            String::from_utf8_lossy(&run.stdout)
                .lines()
                .filter(|l| l.starts_with("| "))
                .map(str::to_string)
                .collect()
        })
        .collect();
    assert!(tables[0].len() >= 4, "{:?}", tables[0]);
    assert_eq!(tables[0], tables[1]);
}
