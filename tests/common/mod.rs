//! Helpers shared by the integration tests: paths, fixtures, running the binary.
#![allow(dead_code)] // each test crate uses a different subset of these helpers

use std::path::{Path, PathBuf};
use std::process::Output;

/// A wall-time limit that no correct run reaches (s). Tests bound their work by budgets that do
/// not depend on the machine's speed (iterations, expansions, epochs); this only ends a run that
/// hangs, so a slow or busy machine gives the same results as a fast one.
pub const SAFETY_NET_S: f64 = 600.0;

/// The nine canonical problems as (robot, instance).
pub const CANONICAL: [(&str, &str); 9] = [
    ("unicycle1_v0", "bugtrap_0"),
    ("unicycle1_v0", "kink_0"),
    ("unicycle1_v0", "parallelpark_0"),
    ("unicycle2_v0", "bugtrap_0"),
    ("unicycle2_v0", "kink_0"),
    ("unicycle2_v0", "parallelpark_0"),
    ("car1_v0", "bugtrap_0"),
    ("car1_v0", "kink_0"),
    ("car1_v0", "parallelpark_0"),
];

/// A path inside the repository.
pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// The problem file of a canonical instance.
pub fn problem_path(robot: &str, instance: &str) -> PathBuf {
    repo(&format!("instances/{robot}/{instance}.yaml"))
}

/// The reference solution of a canonical instance.
pub fn solution_path(robot: &str, instance: &str) -> PathBuf {
    repo(&format!("instances/{robot}/{instance}.solution.yaml"))
}

/// The committed small primitive library of a robot (tests/fixtures/primitives/).
pub fn library_path(robot: &str) -> PathBuf {
    repo(&format!("tests/fixtures/primitives/{robot}.parquet"))
}

/// A JSON fixture from `tests/fixtures/`.
pub fn fixture(name: &str) -> serde_json::Value {
    let text =
        std::fs::read_to_string(repo(&format!("tests/fixtures/{name}"))).expect("fixture exists");
    serde_json::from_str(&text).expect("fixture is JSON")
}

/// A JSON array of numbers as a vector.
pub fn vector(value: &serde_json::Value) -> Vec<f64> {
    value
        .as_array()
        .expect("array")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect()
}

/// Runs the `dbtrain` binary with `args`.
pub fn dbtrain(args: &[&str]) -> Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_dbtrain"))
        .args(args)
        .output()
        .expect("the dbtrain binary runs")
}

/// Runs the `dbtrain` binary with `args` and fails the test, showing its stderr, unless it
/// succeeded.
pub fn dbtrain_ok(args: &[&str]) -> Output {
    let output = dbtrain(args);
    assert!(
        output.status.success(),
        "dbtrain {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// A scratch folder of one test: removed when the test passes, kept when it fails (to look at),
/// so that a suite run leaves nothing behind in the temp dir.
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A fresh scratch folder for one test.
pub fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("dbtrain-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir is writable");
    Scratch(dir)
}

/// Median, min and max of a non-empty sample (the benchmarks' summary).
pub fn median_min_max(v: Vec<f64>) -> (f64, f64, f64) {
    let s = dbtrain::stats::Spread::of(&v).expect("a non-empty, finite sample");
    (s.median, s.min, s.max)
}

/// Writes each case's config text to `dir` and checks that `dbtrain <command> --config` rejects
/// it with exit status 2 and a message naming the expected word (the field) and the file.
pub fn assert_configs_rejected(command: &str, dir: &Path, cases: &[(String, &str)]) {
    for (i, (body, field)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{i}.toml"));
        std::fs::write(&path, body).expect("scratch dir is writable");
        let output = dbtrain(&[command, "--config", path.to_str().expect("utf-8 path")]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{field}: {stderr}");
        assert!(stderr.contains(field), "{field}: {stderr}");
        assert!(
            stderr.contains(&format!("bad{i}.toml")),
            "names the file: {stderr}"
        );
    }
}

/// One db-A* search of `problem` with `library`, as the planner runs one: the library indexed,
/// the problem's roadmap heuristic, the primitives shuffled with seed 0.
pub fn search_once(
    problem: &dbtrain::problem::Problem,
    library: &dbtrain::primitive::PrimitiveLibrary,
    params: &dbtrain::search::SearchParams,
) -> dbtrain::search::SearchOutcome {
    use dbtrain::search::{RoadmapHeuristic, primitive_index, search};
    search(
        problem,
        library,
        &primitive_index(problem, library),
        &RoadmapHeuristic::for_problem(problem),
        params,
        &mut dbtrain::seed::rng_for(0, 0),
    )
}
