//! The long jobs: `dbtrain dataset | train | tune | bench | quickstart`. Each reads a config,
//! takes the same `--config/--out/--seed` flags (`JobArgs`), resumes where it stopped and
//! prints its result.

use std::path::{Path, PathBuf};

/// The flags every config-driven job takes.
#[derive(Debug, Clone, clap::Args)]
pub struct JobArgs {
    /// The job's config (TOML, see configs/<command>/).
    #[arg(long)]
    pub config: PathBuf,
    /// Output folder; the default is named in the command's description.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replaces the config's `seed`, from which every random choice of the job flows.
    #[arg(long)]
    pub seed: Option<u64>,
}

/// Options of `dbtrain dataset`.
#[derive(Debug, Clone, clap::Args)]
pub struct DatasetArgs {
    /// `merge`: only combine the part files (of every shard) into the dataset files.
    #[arg(value_enum)]
    pub action: Option<DatasetAction>,
    /// The config, the output folder and the seed.
    #[command(flatten)]
    pub job: JobArgs,
    /// Process only the instances with index % N == i (i/N, e.g. a Slurm array task id and
    /// count); every shard writes its own part files into the same folder.
    #[arg(long, value_parser = crate::dataset::Shard::parse)]
    pub shard: Option<crate::dataset::Shard>,
}

/// Options of `dbtrain train`.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainArgs {
    /// The config, the run folder and the seed.
    #[command(flatten)]
    pub job: JobArgs,
    /// After training, copy what a repository ships into this new folder: the best epoch's
    /// weights, the config, progress, metrics and plot; no optimizer state, no other epoch.
    /// `train` on the shipped folder goes on from the best epoch's weights.
    #[arg(long, value_name = "DIR")]
    pub ship_to: Option<PathBuf>,
}

/// Options of `dbtrain quickstart`.
#[derive(Debug, Clone, clap::Args)]
pub struct QuickstartArgs {
    /// Output folder (dataset/, model/, bench/).
    #[arg(long, default_value = "runs/quickstart")]
    pub out: PathBuf,
    /// Seed of every random choice: the dataset and training use it, the validation set and
    /// the held-out bench instances seeds derived from it.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// What `dbtrain dataset` does besides building.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DatasetAction {
    /// Combine the part files of every shard into the dataset files.
    Merge,
}

/// `dbtrain dataset`: builds or resumes a dataset (this shard's instances), or merges the parts.
pub fn dataset(args: &DatasetArgs) -> anyhow::Result<()> {
    let job = &args.job;
    let mut config = crate::dataset::DatasetConfig::load(&job.config)?;
    config.seed = job.seed.unwrap_or(config.seed);
    let out = job.out.clone().unwrap_or_else(|| config.default_out());
    if args.action == Some(DatasetAction::Merge) {
        crate::dataset::merge(&config, &out)?;
        eprintln!(
            "merged {} instances into {}",
            config.instances,
            out.display()
        );
        return Ok(());
    }
    let shard = args.shard.unwrap_or(crate::dataset::Shard::ALL);
    let summary = crate::dataset::run(&config, &out, shard, true)?;
    eprintln!("{}", summary.describe(&config.name, &out));
    Ok(())
}

/// `dbtrain train`: trains (or resumes) the models of a training config in `out` (default
/// `runs/<name>/`), and copies its shipped part to `ship_to` when given.
pub fn train(args: &TrainArgs) -> anyhow::Result<()> {
    let job = &args.job;
    let mut config = crate::learn::TrainConfig::load(&job.config)?;
    config.seed = job.seed.unwrap_or(config.seed);
    let run = job.out.clone().unwrap_or_else(|| config.run_dir());
    if let Some(to) = &args.ship_to
        && to.exists()
    {
        anyhow::bail!("--ship-to: {} exists; ship into a new folder", to.display());
    }
    let summary = crate::learn::train(&config, &run, true)?;
    eprintln!("{}", summary.describe());
    if let Some(to) = &args.ship_to {
        let bytes = crate::learn::ship(&run, to)?;
        eprintln!(
            "shipped the best epoch of {} to {} ({:.1} MB)",
            run.display(),
            to.display(),
            bytes as f64 / 1e6
        );
    }
    Ok(())
}

/// `dbtrain bench`: runs (or resumes) the bench of a config in `out` (default
/// `<model>/bench/<name>/`) and prints its tables.
pub fn bench(job: &JobArgs) -> anyhow::Result<()> {
    let mut config = crate::bench::BenchConfig::load(&job.config)?;
    config.seed = job.seed.unwrap_or(config.seed);
    let out = job.out.clone().unwrap_or_else(|| config.default_out());
    if !config.compare.is_empty() {
        let compared = crate::bench::run_all(&config, &out, true)?;
        let table = std::fs::read_to_string(out.join("compare.md")).unwrap_or_default();
        println!("{table}");
        eprintln!(
            "bench: {} runs compared, {} trials in all; wrote {}",
            compared.len(),
            compared.iter().map(|c| c.bench.trials.len()).sum::<usize>(),
            out.join("compare.md").display()
        );
        return Ok(());
    }
    let run = crate::bench::run(&config, &out, true)?;
    let report = std::fs::read_to_string(run.out.join("report.md")).unwrap_or_default();
    println!("{report}");
    eprintln!(
        "bench: {} trials ({} setting×instance units run now, {} done before) in {:.1} s; wrote {}",
        run.trials.len(),
        run.processed,
        run.skipped,
        run.wall_s,
        run.out.display()
    );
    Ok(())
}

/// `dbtrain quickstart`: runs (or resumes) the pipeline at small scale in `out` and prints the
/// bench's table, the validation verdict, the stages' times and the files.
pub fn quickstart(args: &QuickstartArgs) -> anyhow::Result<()> {
    let run = crate::quickstart::run(&args.out, args.seed, true)?;
    println!("{}", crate::quickstart::summary(&run, &args.out));
    Ok(())
}

/// `dbtrain tune`: runs, resumes or joins as one more worker the asynchronous successive-halving
/// search of a tune config in `out` (default `runs/<name>/tune/`) and prints its report.
pub fn tune(job: &JobArgs) -> anyhow::Result<()> {
    let mut config = crate::tune::TuneConfig::load(&job.config)?;
    config.seed = job.seed.unwrap_or(config.seed);
    let out = job
        .out
        .clone()
        .unwrap_or_else(|| Path::new("runs").join(&config.name).join("tune"));
    let run = crate::tune::run(&config, &out, true)?;
    let report = std::fs::read_to_string(run.out.join("report.md")).unwrap_or_default();
    println!("{report}");
    eprintln!(
        "tune: {} trial×rung trainings now ({} results in all, {} worker process(es) so far) in {:.1} s; best trial {} ({}); its config: {}",
        run.trained,
        run.results.len(),
        run.workers,
        run.wall_s,
        run.best,
        run.best_run.display(),
        run.out.join("best.toml").display()
    );
    Ok(())
}
