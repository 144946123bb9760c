//! The trajectory optimizer's corpus: the δ-bounded search results that kMP-db-A* hands to the
//! optimizer, on the canonical problems and on random instances drawn like the training data,
//! dumped once (`dbtrain corpus`) and committed, so that optimizers are compared on exactly the
//! same inputs (`cargo bench --bench trajopt`) without running the search again.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::InputError;
use crate::files::write_atomic;
use crate::planner::{LibrarySource, PlannerParams, SearchResult, default_params, plan_observed};
use crate::primitive::PrimitiveLibrary;
use crate::problem::{InstanceParams, Problem, generate_instance};
use crate::seed::derive_seed;

/// One optimizer input: a problem and the δ-bounded trajectory the search found for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorpusEntry {
    /// Where it comes from, e.g. `bugtrap_0 seed 1 iteration 0` or `random 0007 iteration 0`.
    pub name: String,
    /// True for a canonical problem, false for a random instance.
    pub canonical: bool,
    /// The problem as dynobench YAML text, so an entry needs no other file.
    pub problem: String,
    /// δ of the search that produced the trajectory.
    pub delta: f64,
    /// The δ-bounded trajectory's states.
    pub states: Vec<Vec<f64>>,
    /// Its actions.
    pub actions: Vec<Vec<f64>>,
}

/// The corpus of one robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Corpus {
    /// Robot type name.
    pub robot: String,
    /// The entries, canonical problems first.
    pub entries: Vec<CorpusEntry>,
}

/// What a corpus is made of.
#[derive(Debug, Clone)]
pub struct CorpusSpec {
    /// Canonical problems as (name, YAML text).
    pub problems: Vec<(String, String)>,
    /// Planner seeds per canonical problem (0..seeds).
    pub seeds: u64,
    /// Planner iterations per run: each one whose search finds a path gives an entry.
    pub iterations: usize,
    /// Random instances that gave at least one entry (drawn until this many did).
    pub random: usize,
    /// How random instances are drawn (a dataset config's `[instance]` table).
    pub instance: InstanceParams,
    /// Seed of the random instances and of their planner runs.
    pub seed: u64,
}

/// Seed stream of the corpus's random instances, apart from the datasets' own streams.
const CORPUS_STREAM: u64 = 0xC0_2B05;

/// The planner settings of every corpus run: the robot's defaults with `iterations` as the
/// budget, so the corpus does not depend on the machine's speed (the wall-time limit is a
/// safety net).
fn corpus_params(robot: &str, iterations: usize) -> Result<PlannerParams, InputError> {
    Ok(PlannerParams {
        max_iterations: Some(iterations),
        time_limit_s: 3600.0,
        stop_after_first: false,
        ..default_params(robot)?
    })
}

/// The search results of one planner run, as entries named `label iteration i`.
fn run_entries(
    problem: &Problem,
    text: &str,
    label: &str,
    canonical: bool,
    library: &PrimitiveLibrary,
    params: &PlannerParams,
    seed: u64,
) -> Vec<CorpusEntry> {
    let mut entries = Vec::new();
    let mut record = |found: SearchResult| {
        entries.push(CorpusEntry {
            name: format!("{label} iteration {}", found.iteration),
            canonical,
            problem: text.to_string(),
            delta: found.delta,
            states: found.states.to_vec(),
            actions: found.actions.to_vec(),
        });
    };
    plan_observed(
        problem,
        &mut LibrarySource::new(library.clone()),
        params,
        seed,
        &mut record,
    );
    entries
}

/// Builds the corpus of `robot` with primitives from `library`; `log` hears one line per run.
pub fn build_corpus(
    robot: &str,
    library: &PrimitiveLibrary,
    spec: &CorpusSpec,
    log: &mut dyn FnMut(&str),
) -> anyhow::Result<Corpus> {
    let model = crate::robot::robot_by_name(robot)?;
    let params = corpus_params(robot, spec.iterations)?;
    let mut entries = Vec::new();
    for (name, text) in &spec.problems {
        let problem = Problem::from_yaml(text, name)?;
        anyhow::ensure!(
            problem.robot.name() == robot,
            "{name}: a {} problem, not {robot}",
            problem.robot.name()
        );
        for seed in 0..spec.seeds {
            let found = run_entries(
                &problem,
                text,
                &format!("{name} seed {seed}"),
                true,
                library,
                &params,
                seed,
            );
            log(&format!(
                "{name} seed {seed}: {} search results",
                found.len()
            ));
            entries.extend(found);
        }
    }
    let model: std::sync::Arc<dyn crate::robot::Robot> = model.into();
    let (mut instances, mut index) = (0, 0u64);
    while instances < spec.random {
        anyhow::ensure!(
            index < 10 * spec.random as u64 + 10,
            "only {instances} of {index} random instances gave a search result"
        );
        let instance_seed = derive_seed(spec.seed, &[CORPUS_STREAM]);
        let instance = generate_instance(model.clone(), &spec.instance, instance_seed, index)?;
        let label = format!("random {index:04}");
        let found = run_entries(
            &instance.problem,
            &instance.to_yaml(),
            &label,
            false,
            library,
            &params,
            derive_seed(spec.seed, &[CORPUS_STREAM, index]),
        );
        log(&format!("{label}: {} search results", found.len()));
        instances += usize::from(!found.is_empty());
        entries.extend(found);
        index += 1;
    }
    Ok(Corpus {
        robot: robot.to_string(),
        entries,
    })
}

impl Corpus {
    /// Writes the corpus as MessagePack, atomically.
    pub fn save(&self, path: &Path) -> Result<(), InputError> {
        let bytes = rmp_serde::to_vec_named(self).map_err(|e| InputError::Syntax {
            file: path.display().to_string(),
            message: format!("cannot encode the corpus: {e}"),
        })?;
        write_atomic(path, &bytes)
    }

    /// Reads a corpus written by `save`.
    pub fn load(path: &Path) -> Result<Corpus, InputError> {
        let bytes = std::fs::read(path).map_err(|e| InputError::io(path, e))?;
        rmp_serde::from_slice(&bytes).map_err(|e| InputError::Syntax {
            file: path.display().to_string(),
            message: format!("not a dbtrain optimizer corpus: {e}"),
        })
    }
}
