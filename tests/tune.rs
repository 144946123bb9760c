//! `dbtrain tune` end to end on the tiny data: asynchronous successive halving over three trials,
//! a shared baseline, the report, results and best config, resume, a diverging trial that fails
//! alone, clear config errors, and several worker processes on one study, one of them killed.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};

use common::{SAFETY_NET_S, dbtrain, dbtrain_ok, repo, scratch};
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
        stderr.contains("4 trial×rung trainings now (4 results in all,"),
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
        stderr.contains("0 trial×rung trainings now (4 results in all,"),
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
        let ablation = path.to_str().unwrap().ends_with("_ablation.toml");
        if ablation {
            // One full-length rung, and every condition set of the space trained once.
            assert_eq!(config.rungs().len(), 1, "{}", path.display());
            let mut sets: Vec<_> = (0..config.trials)
                .map(|t| config.trial(t, 1).conditions)
                .collect();
            sets.sort_by_key(|s| format!("{s:?}"));
            sets.dedup();
            assert_eq!(
                sets.len(),
                config.space.conditions.len(),
                "{}",
                path.display()
            );
            assert_eq!(config.trials, sets.len());
        } else {
            assert!(config.rungs().len() >= 2, "{}", path.display());
        }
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
            let run = dbtrain_ok(&[
                "tune",
                "--config",
                config.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ]);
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

/// The rows of the report table that `dbtrain tune` prints.
fn table(stdout: &[u8]) -> Vec<String> {
    String::from_utf8_lossy(stdout)
        .lines()
        .filter(|l| l.starts_with("| "))
        .map(str::to_string)
        .collect()
}

/// The journal's entries as JSON values.
fn journal(out: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(out.join("study.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

#[test]
fn workers_share_one_study_and_pick_up_a_killed_workers_training() {
    let dir = scratch("tune_workers");
    let config = tiny_tune(&dir, |text| text.replace("trials = 3", "trials = 5"));
    let tune = |out: &Path| {
        let mut command = Command::new(env!("CARGO_BIN_EXE_dbtrain"));
        command.args([
            "tune",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        command
    };
    // The reference: one worker process, one training at a time.
    let one = tune(&dir.join("one")).output().unwrap();
    assert!(
        one.status.success(),
        "{}",
        String::from_utf8_lossy(&one.stderr)
    );
    let reference = table(&one.stdout);
    assert!(reference.len() >= 6, "{reference:?}");

    // Three worker processes on another study of the same config: the first is killed in the
    // middle of its second training, the two others join and finish the study.
    let out = dir.join("many");
    let mut first = tune(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let clock = std::time::Instant::now();
    let ops =
        |entries: &[serde_json::Value], op: &str| entries.iter().filter(|e| e["op"] == op).count();
    while !(ops(&journal(&out), "done") == 1 && ops(&journal(&out), "claim") == 2) {
        assert!(
            clock.elapsed().as_secs_f64() < SAFETY_NET_S,
            "no second claim"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    first.kill().unwrap();
    first.wait().unwrap();
    let before = journal(&out);
    let killed = before
        .iter()
        .rfind(|e| e["op"] == "claim")
        .cloned()
        .unwrap();
    assert_eq!(
        ops(&before, "done"),
        1,
        "killed in the middle of a training"
    );

    let joined: Vec<_> = (0..2)
        .map(|_| {
            tune(&out)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for worker in joined {
        let output = worker.wait_with_output().unwrap();
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        assert_eq!(
            table(&output.stdout),
            reference,
            "the same study as one worker's"
        );
    }

    let entries = journal(&out);
    let key = |e: &serde_json::Value| (e["trial"].clone(), e["rung"].clone());
    let mut done: Vec<_> = entries
        .iter()
        .filter(|e| e["op"] == "done")
        .map(|e| key(&e["result"]))
        .collect();
    let trainings = done.len();
    done.sort_by_key(|k| format!("{k:?}"));
    done.dedup();
    assert_eq!(done.len(), trainings, "no trial × rung trained twice");
    assert_eq!(
        trainings,
        ops(&journal(&dir.join("one")), "done"),
        "as many trainings as one worker's"
    );
    let retaken: Vec<_> = entries
        .iter()
        .filter(|e| e["op"] == "claim" && key(e) == key(&killed))
        .map(|e| e["process"]["pid"].clone())
        .collect();
    assert_eq!(
        retaken.len(),
        2,
        "the killed worker's training was claimed again"
    );
    assert_ne!(retaken[0], retaken[1]);
    let pids: std::collections::BTreeSet<String> = entries
        .iter()
        .filter(|e| e["op"] == "claim")
        .map(|e| e["process"]["pid"].to_string())
        .collect();
    assert_eq!(pids.len(), 3, "three workers took part");
}
