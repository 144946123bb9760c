//! `dbtrain quickstart`: the whole pipeline at small scale for unicycle1_v0 — a dataset of
//! solved random instances, one diffusion model per primitive length trained with the
//! planner-in-the-loop score, and a bench of the models against the baseline on held-back
//! instances — so that a new user sees the tool do its job in minutes on a laptop, from configs
//! embedded in the binary (`configs/quickstart/`). Every stage resumes as its own command does.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;

use crate::bench::{BenchConfig, BenchRun};
use crate::dataset::{DatasetConfig, Shard};
use crate::learn::{TrainConfig, TrainSummary};

/// The embedded stage configs, as in `configs/quickstart/`.
const DATASET_TOML: &str = include_str!("../configs/quickstart/dataset.toml");
const TRAIN_TOML: &str = include_str!("../configs/quickstart/train.toml");
const BENCH_TOML: &str = include_str!("../configs/quickstart/bench.toml");

/// How far the seeds of the validation set and of the held-out bench instances are from the
/// dataset's, so that none of the three sets shares an instance.
const VALIDATION_SEED_OFFSET: u64 = 1_000_003;
const BENCH_SEED_OFFSET: u64 = 777;

/// The three stage configs of a quickstart in `out` with `seed`.
#[derive(Debug, Clone)]
pub struct QuickstartConfigs {
    /// Stage 1: the dataset, built into `out/dataset`.
    pub dataset: DatasetConfig,
    /// Stage 2: the models, trained into `out/model`.
    pub train: TrainConfig,
    /// Stage 3: the bench, written to `out/bench`.
    pub bench: BenchConfig,
}

impl QuickstartConfigs {
    /// The embedded configs with their folders under `out`, every seed derived from `seed`.
    pub fn new(out: &Path, seed: u64) -> anyhow::Result<QuickstartConfigs> {
        let mut dataset = DatasetConfig::from_toml(
            DATASET_TOML,
            "configs/quickstart/dataset.toml",
            "quickstart",
        )?;
        dataset.seed = seed;
        let mut train = TrainConfig::from_toml(TRAIN_TOML, "configs/quickstart/train.toml")?;
        train.seed = seed;
        train.dataset = dataset_dir(out);
        train.dataset_config = None;
        train.evaluation.seed = seed.wrapping_add(VALIDATION_SEED_OFFSET);
        let mut bench =
            BenchConfig::from_toml(BENCH_TOML, "configs/quickstart/bench.toml", "quickstart")?;
        bench.seed = seed.wrapping_add(BENCH_SEED_OFFSET);
        bench.model = model_dir(out);
        Ok(QuickstartConfigs {
            dataset,
            train,
            bench,
        })
    }
}

fn dataset_dir(out: &Path) -> PathBuf {
    out.join("dataset")
}

fn model_dir(out: &Path) -> PathBuf {
    out.join("model")
}

fn bench_dir(out: &Path) -> PathBuf {
    out.join("bench")
}

/// What a quickstart did: each stage's result and wall time (s).
#[derive(Debug, Clone)]
pub struct Quickstart {
    /// The training stage's summary (scores against the baseline's).
    pub train: TrainSummary,
    /// The bench stage's trials.
    pub bench: BenchRun,
    /// Wall time of the dataset, training and bench stages in this run (s).
    pub stage_s: [f64; 3],
}

/// Runs (or resumes) the three stages in `out`, with a heading and a progress bar per stage
/// when `progress` is set.
pub fn run(out: &Path, seed: u64, progress: bool) -> anyhow::Result<Quickstart> {
    let configs = QuickstartConfigs::new(out, seed)?;
    let heading = |text: String| {
        if progress {
            crate::progress::line(text);
        }
    };
    let mut stage_s = [0.0; 3];

    let clock = Instant::now();
    let d = &configs.dataset;
    heading(format!(
        "[1/3] dataset: {} random {} instances × {} planner runs, cut into windows of {:?} actions → {}",
        d.instances,
        d.robot,
        d.repeats,
        d.lengths,
        dataset_dir(out).display()
    ));
    let dataset =
        crate::dataset::run(d, &dataset_dir(out), Shard::ALL, progress).context("dataset stage")?;
    heading(format!(
        "      {}",
        dataset.describe(&d.name, &dataset_dir(out))
    ));
    stage_s[0] = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let t = &configs.train;
    heading(format!(
        "[2/3] train: one DDPM per length, {} epochs, scored by the planner every {} epochs → {}",
        t.training.epochs,
        t.evaluation.every,
        model_dir(out).display()
    ));
    let train = crate::learn::train(t, &model_dir(out), progress).context("training stage")?;
    heading(format!("      {}", train.describe()));
    stage_s[1] = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let b = &configs.bench;
    heading(format!(
        "[3/3] bench: models vs baseline on {} held-back instances × {} trials → {}",
        b.instances,
        b.trials,
        bench_dir(out).display()
    ));
    let bench = crate::bench::run(b, &bench_dir(out), progress).context("bench stage")?;
    stage_s[2] = clock.elapsed().as_secs_f64();
    Ok(Quickstart {
        train,
        bench,
        stage_s,
    })
}

/// What the quickstart prints at the end: the bench's main table, what the validation score
/// says about the models, each stage's time and where the files are.
pub fn summary(quickstart: &Quickstart, out: &Path) -> String {
    let mut text = String::from("\n## The models against the baseline on held-back instances\n\n");
    text.push_str(&crate::bench::random_table(&crate::bench::summarize(
        &quickstart.bench.trials,
    )));
    text.push_str(
        "\np: success (%); d: time to the first solution (s), the planning loop only (the paper's) \
         and with the models' sampling added (what you wait for); c_best: best cost (s); r: the \
         models' regret against the baseline's median on the same instance (%, negative is \
         better); r_c first floor: the r_c first of a first solution as cheap as the cheapest \
         that any trial found on the instance (how low r_c first can go there). Cells: median \
         [25 %, 75 %].\n\n",
    );
    let train = &quickstart.train;
    text.push_str(&match train.best {
        Some((score, epoch)) if score > train.baseline_score => format!(
            "Validation: the models score {score:.2} at their best epoch ({epoch}) against the \
             baseline's {:.2}, so they help on instances they did not see.\n",
            train.baseline_score
        ),
        Some((score, epoch)) => format!(
            "Validation: at this scale the models do not beat the baseline's score (best {score:.2} \
             at epoch {epoch} against {:.2}; the score weighs success, end-to-end duration and cost \
             on 10 validation instances). The shipped default models (runs/unicycle1_v0, from \
             configs/train/unicycle1_v0.toml: 2000 instances, 100 epochs) and their held-out \
             bench are in the README's Results.\n",
            train.baseline_score
        ),
        None => "Validation: no score was taken.\n".into(),
    });
    let total: f64 = quickstart.stage_s.iter().sum();
    let share = |s: f64| 100.0 * s / total.max(1e-9);
    let [d, t, b] = quickstart.stage_s;
    text.push_str(&format!(
        "Time in this run: {total:.0} s — dataset {d:.0} s ({:.0} %), training {t:.0} s ({:.0} %), \
         bench {b:.0} s ({:.0} %); a stage done before takes no time.\n\n",
        share(d),
        share(t),
        share(b)
    ));
    let bench = bench_dir(out);
    let model = model_dir(out);
    text.push_str(&format!(
        "Files:\n  {}  the bench's report (every table)\n  {}  regrets per trial\n  {}  \
         success and best cost against wall time\n  {}  loss and score over the epochs\n  {}  \
         the models: `dbtrain plan --model {} --problem instances/unicycle1_v0/bugtrap_0.yaml \
         --out plan.yaml`\n",
        bench.join("report.md").display(),
        bench.join("regret.svg").display(),
        bench.join("anytime.svg").display(),
        model.join("training.svg").display(),
        model.display(),
        model.display(),
    ));
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_configs_live_under_the_output_folder_with_separate_seeds() {
        let out = Path::new("/tmp/somewhere");
        let configs = QuickstartConfigs::new(out, 5).unwrap();
        assert_eq!(configs.dataset.robot, "unicycle1_v0");
        assert_eq!(configs.train.dataset, out.join("dataset"));
        assert_eq!(configs.train.dataset_config, None);
        assert_eq!(configs.bench.model, out.join("model"));
        // The dataset, the validation set and the bench draw their instances from three seeds.
        let seeds = [
            configs.dataset.seed,
            configs.train.evaluation.seed,
            configs.bench.seed,
        ];
        assert_eq!(
            seeds,
            [5, 5 + VALIDATION_SEED_OFFSET, 5 + BENCH_SEED_OFFSET]
        );
        assert_eq!(configs.train.seed, 5);
        // The bench holds instances back from the training data: same instance parameters.
        assert_eq!(configs.bench.instance, configs.dataset.instance);
        assert_eq!(configs.train.lengths, configs.dataset.lengths);
    }

    #[test]
    fn the_configs_in_the_repository_are_the_embedded_ones_and_run_by_hand() {
        // `dbtrain <stage> --config configs/quickstart/<stage>.toml --out runs/quickstart/<stage>`
        // is the same stage, as the files' comments say.
        let by_hand = TrainConfig::load(Path::new("configs/quickstart/train.toml")).unwrap();
        let embedded = QuickstartConfigs::new(Path::new("runs/quickstart"), 0).unwrap();
        assert_eq!(by_hand.dataset, embedded.train.dataset);
        assert_eq!(by_hand.evaluation.seed, embedded.train.evaluation.seed);
        let bench = BenchConfig::from_toml(
            &std::fs::read_to_string("configs/quickstart/bench.toml").unwrap(),
            "bench.toml",
            "quickstart",
        )
        .unwrap();
        assert_eq!(bench.model, embedded.bench.model);
        assert_eq!(bench.seed, embedded.bench.seed);
    }
}
