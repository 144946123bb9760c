//! `dbtrain corpus`: the trajectory optimizer's corpus, the search results kMP-db-A* hands
//! to the optimizer, for `cargo bench --bench trajopt`.

use std::path::Path;

use anyhow::Context;

use super::plan::default_library;

/// Options of `dbtrain corpus`.
#[derive(Debug, Clone, clap::Args)]
pub struct CorpusArgs {
    /// Robot type, e.g. car1_v0.
    #[arg(long)]
    pub robot: String,
    /// Folder of canonical problems: every `*.yaml` in it but solutions [default:
    /// instances/<robot>].
    #[arg(long, value_name = "DIR")]
    pub problems: Option<std::path::PathBuf>,
    /// Dataset config whose `[instance]` table draws the random instances [default:
    /// configs/dataset/<robot>.toml].
    #[arg(long, value_name = "FILE")]
    pub dataset_config: Option<std::path::PathBuf>,
    /// Planner seeds per canonical problem.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Planner iterations per run; each search that finds a path gives an entry.
    #[arg(long, default_value_t = 2)]
    pub iterations: usize,
    /// Random instances (each with at least one search result).
    #[arg(long, default_value_t = 20)]
    pub random: usize,
    /// Seed of the random instances and their planner runs.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output file (MessagePack) [default: benches/corpus/<robot>.msgpack].
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
}

/// `dbtrain corpus`: plans on the canonical problems and random instances with the default
/// library and writes every search result the optimizer would get.
pub fn corpus(args: &CorpusArgs) -> anyhow::Result<()> {
    let model = crate::robot::robot_by_name(&args.robot)?;
    if args.iterations == 0 {
        anyhow::bail!("--iterations: must be at least 1");
    }
    let folder = args
        .problems
        .clone()
        .unwrap_or_else(|| Path::new("instances").join(&args.robot));
    let mut files: Vec<_> = std::fs::read_dir(&folder)
        .with_context(|| format!("--problems: cannot read {}", folder.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.to_string_lossy();
            name.ends_with(".yaml") && !name.ends_with(".solution.yaml")
        })
        .collect();
    files.sort();
    let mut problems = Vec::new();
    for file in &files {
        let name = file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        problems.push((name, crate::files::read_text(file)?));
    }
    let dataset = args
        .dataset_config
        .clone()
        .unwrap_or_else(|| Path::new("configs/dataset").join(format!("{}.toml", args.robot)));
    let instance = crate::dataset::DatasetConfig::load(&dataset)?.instance;
    let spec = crate::corpus::CorpusSpec {
        problems,
        seeds: args.seeds,
        iterations: args.iterations,
        random: args.random,
        instance,
        seed: args.seed,
    };
    let library = default_library(model.as_ref())?;
    let clock = std::time::Instant::now();
    let corpus = crate::corpus::build_corpus(&args.robot, &library, &spec, &mut |line| {
        eprintln!("{line}")
    })?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("benches/corpus").join(format!("{}.msgpack", args.robot)));
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("--out: cannot create {}", parent.display()))?;
    }
    corpus.save(&out)?;
    eprintln!(
        "wrote {} entries ({} canonical) to {} in {:.1} s",
        corpus.entries.len(),
        corpus.entries.iter().filter(|e| e.canonical).count(),
        out.display(),
        clock.elapsed().as_secs_f64()
    );
    Ok(())
}
