//! `dbtrain bench` end to end on tiny models: the paper's tables, one Parquet row per trial, a
//! regret plot, resume after a lost part with identical results, a rerun with another seed
//! refused without touching the folder, several runs compared (one of them unconditional), and
//! clear config errors.

mod common;

use common::{dbtrain, dbtrain_ok, repo, scratch};
use dbtrain::dataset::{DatasetConfig, Shard};
use dbtrain::learn::{TrainConfig, train};
use polars::prelude::*;

/// (instance, setting, trial, arm, solved, first cost, best cost, iterations) of every trial:
/// what does not depend on the machine's speed when the iteration budget binds.
fn outcomes(out: &std::path::Path) -> Vec<String> {
    let frame = ParquetReader::new(std::fs::File::open(out.join("results.parquet")).unwrap())
        .finish()
        .unwrap();
    let pick = [
        "instance",
        "setting",
        "trial",
        "arm",
        "solved",
        "first_cost",
        "best_cost",
        "iterations",
    ];
    (0..frame.height())
        .map(|i| {
            pick.iter()
                .map(|name| format!("{}", frame.column(name).unwrap().get(i).unwrap()))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect()
}

#[test]
fn bench_writes_tables_results_and_plot_and_resumes() {
    let dir = scratch("bench");
    let dataset_dir = dir.join("dataset");
    let dataset = DatasetConfig::load(&repo("configs/dataset/tiny.toml")).unwrap();
    dbtrain::dataset::run(&dataset, &dataset_dir, Shard::ALL, false).unwrap();
    let mut training = TrainConfig::load(&repo("configs/train/tiny.toml")).unwrap();
    training.dataset = dataset_dir;
    training.dataset_config = None;
    training.training.epochs = 10;
    let run = dir.join("run");
    train(&training, &run, false).unwrap();

    let text = std::fs::read_to_string(repo("configs/bench/tiny.toml"))
        .unwrap()
        .replace("runs/tiny", run.to_str().unwrap())
        .replace(
            "instances/unicycle1_v0/parallelpark_0.yaml",
            repo("instances/unicycle1_v0/parallelpark_0.yaml")
                .to_str()
                .unwrap(),
        );
    let config = dir.join("tiny.toml");
    std::fs::write(&config, text).unwrap();
    let out = dir.join("out");
    let args = [
        "bench",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let first = dbtrain_ok(&args);
    let stdout = String::from_utf8_lossy(&first.stdout);
    for heading in [
        "## Random instances",
        "## Canonical instances",
        "| default |",
        "| primitives0=150 |",
        "| parallelpark_0 |",
    ] {
        assert!(stdout.contains(heading), "{heading}: {stdout}");
    }
    // (2 random instances × 2 settings + 1 canonical) × 2 trials × 2 arms.
    let results = outcomes(&out);
    assert_eq!(results.len(), 20);
    assert!(
        results.iter().any(|r| r.contains("\"model\""))
            && results.iter().any(|r| r.contains("\"baseline\""))
    );
    let svg = std::fs::read_to_string(out.join("regret.svg")).unwrap();
    assert!(svg.starts_with("<svg"), "a real plot");
    let anytime = std::fs::read_to_string(out.join("anytime.svg")).unwrap();
    assert!(
        anytime.starts_with("<svg") && anytime.contains("<polyline"),
        "curves over time"
    );
    // The anytime columns: every solved trial's first solution is the first of its list.
    let frame = ParquetReader::new(std::fs::File::open(out.join("results.parquet")).unwrap())
        .finish()
        .unwrap();
    let times = frame.column("solution_times_s").unwrap().list().unwrap();
    let durations = frame.column("duration_s").unwrap().f64().unwrap();
    for i in 0..frame.height() {
        let first = times
            .get_as_series(i)
            .and_then(|s| s.f64().ok().and_then(|v| v.iter().next().flatten()));
        assert_eq!(first, durations.get(i), "row {i}");
    }
    assert!(out.join("instances/0001.yaml").exists());
    assert!(
        std::fs::read_to_string(out.join("report.md"))
            .unwrap()
            .contains("logical cores")
    );

    // A lost part is recomputed, with the same outcomes; the others are kept.
    let parts: Vec<_> = std::fs::read_dir(out.join("parts"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(parts.len(), 5);
    std::fs::remove_file(&parts[0]).unwrap();
    let second = dbtrain(&args);
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(second.status.success(), "{stderr}");
    assert!(
        stderr.contains("1 setting×instance units run now, 4 done before"),
        "{stderr}"
    );
    assert_eq!(outcomes(&out), results);

    // Another seed is another bench: refused before anything in the folder is touched.
    let config_before = std::fs::read_to_string(out.join("config.toml")).unwrap();
    let third = dbtrain(&[&args[..], &["--seed", "1"]].concat());
    let stderr = String::from_utf8_lossy(&third.stderr);
    assert!(
        !third.status.success() && stderr.contains("fingerprint"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("config.toml")).unwrap(),
        config_before
    );
}

#[test]
fn bad_bench_configs_name_the_field() {
    let dir = scratch("bench_bad");
    let run = repo("configs"); // a folder, but not a training run
    let cases = vec![
        ("robot = 'unicycle1_v0'\n".to_string(), "model"),
        (
            format!("robot = 'unicycle1_v0'\nmodel = '{}'\n", run.display()),
            "not a training run",
        ),
        ("robot = 'boat'\nmodel = 'm'\n".to_string(), "robot"),
        (
            "robot = 'unicycle1_v0'\nmodel = 'm'\ntrials = 0\n".to_string(),
            "trials",
        ),
        (
            "robot = 'unicycle1_v0'\nmodel = 'm'\ncolour = 1\n".to_string(),
            "colour",
        ),
        (
            "robot = 'unicycle1_v0'\nmodel = 'm'\n[planner]\ndelta = -1.0\n".to_string(),
            "delta",
        ),
    ];
    common::assert_configs_rejected("bench", &dir, &cases);
}

#[test]
fn shipped_bench_configs_parse() {
    for entry in std::fs::read_dir(repo("configs/bench")).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let config =
            dbtrain::bench::BenchConfig::from_toml(&text, &path.display().to_string(), "x")
                .unwrap_or_else(|e| panic!("{e}"));
        assert!(config.trials > 0 && !config.settings().is_empty());
    }
}

#[test]
fn a_bench_compares_runs_each_against_the_same_baseline() {
    let dir = scratch("bench_compare");
    let dataset_dir = dir.join("dataset");
    let dataset = DatasetConfig::load(&repo("configs/dataset/tiny.toml")).unwrap();
    dbtrain::dataset::run(&dataset, &dataset_dir, Shard::ALL, false).unwrap();
    let runs: Vec<std::path::PathBuf> = [true, false]
        .iter()
        .map(|&conditioned| {
            let mut training = TrainConfig::load(&repo("configs/train/tiny.toml")).unwrap();
            training.dataset = dataset_dir.clone();
            training.dataset_config = None;
            training.training.epochs = 5;
            training.evaluation.every = 5;
            if !conditioned {
                training.conditions.clear();
            }
            let run = dir.join(if conditioned {
                "paper"
            } else {
                "unconditional"
            });
            train(&training, &run, false).unwrap();
            run
        })
        .collect();
    let text = std::fs::read_to_string(repo("configs/bench/tiny.toml"))
        .unwrap()
        .replace(
            "model = \"runs/tiny\"",
            &format!(
                "model = {:?}\ncompare = [{:?}]",
                runs[0].to_str().unwrap(),
                runs[1].to_str().unwrap()
            ),
        )
        .replace(
            "canonical = [\"instances/unicycle1_v0/parallelpark_0.yaml\"]",
            "",
        )
        .replace("primitives = [150]", "");
    let config = dir.join("compare.toml");
    std::fs::write(&config, text).unwrap();
    let out = dir.join("out");
    let output = dbtrain_ok(&[
        "bench",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let rows: Vec<&str> = stdout.lines().filter(|l| l.starts_with("| `")).collect();
    // Two runs in the wall-time table, the same two in the work-unit and interval ones.
    assert_eq!(rows.len(), 6, "{stdout}");
    for pair in rows.chunks(2) {
        assert!(
            pair[0].contains("rel_cost+rel_loc") && pair[1].contains("(none)"),
            "{stdout}"
        );
    }
    assert!(stdout.contains("r_d work (%)"), "{stdout}");
    assert!(stdout.contains("95 % interval"), "{stdout}");
    // Each run has its own bench, and their baselines are the same trials.
    let baseline = |folder: &str| -> Vec<String> {
        outcomes(&out.join("runs").join(folder))
            .into_iter()
            .filter(|r| r.contains("\"baseline\""))
            .collect()
    };
    let first = baseline("00_paper");
    assert_eq!(first.len(), 4);
    assert_eq!(first, baseline("01_unconditional"));
    assert!(out.join("runs/01_unconditional/report.md").exists());
}
