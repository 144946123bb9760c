//! The training dataset: rows are exact primitives with sane conditions, the same seed gives the
//! same dataset, an interrupted run resumes to the same dataset, and bad configs are named.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::{dbtrain, dbtrain_ok, repo, scratch};
use dbtrain::dataset::{DatasetConfig, Shard, decode_features, feature_len, read_rows, rows_file};
use dbtrain::robot::MAX_NX;
use polars::prelude::*;

fn tiny() -> DatasetConfig {
    DatasetConfig::load(&repo("configs/dataset/tiny.toml")).expect("tiny config loads")
}

fn files(dir: &Path, config: &DatasetConfig) -> Vec<Vec<u8>> {
    let mut names: Vec<_> = config.lengths.iter().map(|&l| rows_file(dir, l)).collect();
    names.push(dir.join("manifest.toml"));
    names
        .iter()
        .map(|p| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .collect()
}

/// Rows decode to canonical starts whose actions roll out within the robot's bounds.
fn check_rows(dir: &Path, config: &DatasetConfig) {
    let robot = config.robot_model();
    let (lb, ub) = robot.control_bounds();
    let mut total = 0;
    for &length in &config.lengths {
        let rows = read_rows(&rows_file(dir, length)).unwrap();
        assert!(!rows.is_empty(), "length {length} has rows");
        total += rows.len();
        for row in &rows {
            assert_eq!(row.length as usize, length);
            assert_eq!(row.actions.len(), length * robot.nu());
            assert_eq!(row.start.len(), feature_len(robot.as_ref()));
            assert!(
                row.rel_cost > 0.0 && row.rel_cost <= 1.0,
                "{}",
                row.rel_cost
            );
            assert!((0.0..=1.0).contains(&row.rel_loc), "{}", row.rel_loc);
            assert!(row.density >= 0.09 && row.density <= 0.22);
            let mut x = [0.0; MAX_NX];
            decode_features(robot.as_ref(), &row.start, &mut x);
            let mut next = [0.0; MAX_NX];
            for u in row.actions.chunks(robot.nu()) {
                for (j, v) in u.iter().enumerate() {
                    assert!(*v >= lb[j] - 1e-9 && *v <= ub[j] + 1e-9, "control {v}");
                }
                robot.step(&x[..robot.nx()], u, &mut next[..robot.nx()]);
                x = next;
                assert_eq!(robot.state_violation(&x[..robot.nx()]), 0.0);
            }
        }
    }
    let stats = ParquetReader::new(std::fs::File::open(dir.join("instances.parquet")).unwrap())
        .finish()
        .unwrap();
    assert_eq!(stats.height(), config.instances);
    let rows: u32 = stats.column("rows").unwrap().u32().unwrap().sum().unwrap();
    assert_eq!(rows as usize, total, "instances.parquet counts every row");
}

#[test]
fn the_dataset_is_valid_reproducible_and_resumable() {
    let config = tiny();
    let first = scratch("dataset-first");
    let summary = dbtrain::dataset::run(&config, &first, Shard::ALL, false).unwrap();
    assert!(summary.merged && summary.processed == config.instances);
    assert!(
        summary.solved >= config.instances - 1,
        "tiny instances are easy"
    );
    check_rows(&first, &config);

    // The same seed, in two shards run one after the other: byte-identical files.
    let sharded = scratch("dataset-sharded");
    let half =
        dbtrain::dataset::run(&config, &sharded, Shard::parse("1/2").unwrap(), false).unwrap();
    assert!(!half.merged);
    assert!(
        dbtrain::dataset::merge(&config, &sharded).is_err(),
        "merge needs every shard"
    );
    let rest =
        dbtrain::dataset::run(&config, &sharded, Shard::parse("0/2").unwrap(), false).unwrap();
    assert!(rest.merged);
    assert!(
        files(&first, &config) == files(&sharded, &config),
        "same seed, same dataset"
    );

    // Killed part-way, then rerun: the same final dataset.
    let resumed = scratch("dataset-resumed");
    let out = resumed.to_str().unwrap();
    let config_path = repo("configs/dataset/tiny.toml");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_dbtrain"))
        .args([
            "dataset",
            "--config",
            config_path.to_str().unwrap(),
            "--out",
            out,
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let clock = Instant::now();
    let parts = resumed.join("parts");
    while clock.elapsed() < Duration::from_secs_f64(common::SAFETY_NET_S) {
        let done = std::fs::read_dir(&parts).map(|d| d.count()).unwrap_or(0);
        if done >= 1 {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    dbtrain_ok(&[
        "dataset",
        "--config",
        config_path.to_str().unwrap(),
        "--out",
        out,
    ]);
    assert!(
        files(&first, &config) == files(&resumed, &config),
        "resumed = uninterrupted"
    );

    // Another seed: another dataset; its parts are refused in the old folder.
    let other = DatasetConfig::from_toml(
        &std::fs::read_to_string(&config_path)
            .unwrap()
            .replace("seed = 0", "seed = 9"),
        "other.toml",
        "tiny",
    )
    .unwrap();
    let error = dbtrain::dataset::run(&other, &first, Shard::ALL, false).unwrap_err();
    assert!(
        error.to_string().contains("different dataset config"),
        "{error}"
    );
}

#[test]
fn bad_configs_name_the_field() {
    let dir = scratch("dataset-bad");
    let text = std::fs::read_to_string(repo("configs/dataset/tiny.toml")).unwrap();
    let cases = [
        (text.replace("robot = \"unicycle1_v0\"", ""), "robot"),
        (
            text.replace("robot = \"unicycle1_v0\"", "robot = \"rocket\""),
            "rocket",
        ),
        (text.replace("instances = 6", "instances = 0"), "instances"),
        (
            text.replacen("time_limit_s = 300.0", "time_limit_s = 0.0", 1),
            "planner.time_limit_s",
        ),
        (
            text.replace(
                "trajopt.time_limit_s = 300.0",
                "trajopt.time_limit_s = -1.0",
            ),
            "planner.trajopt.time_limit_s",
        ),
        (
            text.replace("lengths = [5, 10, 15, 20]", "lengths = []"),
            "lengths",
        ),
        (
            text.replace("[0.1, 0.2]", "[0.3, 0.2]"),
            "instance.density_range",
        ),
    ];
    common::assert_configs_rejected("dataset", &dir, &cases);
    // An output folder that cannot be created (below a regular file).
    let blocker = dir.join("file");
    std::fs::write(&blocker, "x").unwrap();
    let output = dbtrain(&[
        "dataset",
        "--config",
        repo("configs/dataset/tiny.toml").to_str().unwrap(),
        "--out",
        blocker.join("ds").to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("cannot create"), "{stderr}");
    let output = dbtrain(&[
        "dataset",
        "--config",
        repo("configs/dataset/tiny.toml").to_str().unwrap(),
        "--shard",
        "2/2",
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("--shard"));
}

#[test]
fn every_shipped_dataset_config_loads() {
    for robot in [
        "unicycle1_v0",
        "unicycle2_v0",
        "car1_v0",
        "unicycle1_v0_medium",
        "car1_v0_medium",
        "tiny",
    ] {
        let config = DatasetConfig::load(&repo(&format!("configs/dataset/{robot}.toml")))
            .unwrap_or_else(|e| panic!("{robot}: {e}"));
        assert!(
            config.planner.max_iterations.is_some(),
            "{robot}: reproducible budget"
        );
    }
}
