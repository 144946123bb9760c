//! What the model arm pays before planning: the time to draw one problem's samples with the
//! architecture of each robot's default training config (`configs/train/<robot>.toml`), for
//! several numbers S of network evaluations per sample (strided sampling; S = T is the paper's
//! ancestral sampling). A problem asks for cache_factor·n₀ samples (n₀ from the robot's planner
//! config), split over the lengths' models by their fractions; each figure is the median of 25
//! draws on one thread.
//!
//! The weights are freshly initialized: sampling time does not depend on them. How many samples
//! decode into valid primitives does, so the end-to-end figure with trained models comes from
//! `dbtrain bench` (its "d_M + sampling" column). Run with `cargo bench --bench sampling`.

use std::time::Instant;

use dbtrain::diffusion::Trainer;
use dbtrain::learn::{TrainConfig, condition_len, sample_len};
use dbtrain::planner::default_params;
use dbtrain::robot::robot_by_name;
use dbtrain::seed::rng_for;

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    println!("| robot | network | T | samples per problem | S | sampling per problem (ms) |");
    println!("|---|---|---|---|---|---|");
    for name in ["unicycle1_v0", "unicycle2_v0", "car1_v0"] {
        let path = common::repo(&format!("configs/train/{name}.toml"));
        let config = TrainConfig::load(&path).expect("a default training config");
        let robot = robot_by_name(name).expect("a robot");
        let total = config.sampling.cache_factor
            * default_params(name)
                .expect("embedded planner config")
                .primitives;
        let models: Vec<_> = config
            .lengths
            .iter()
            .zip(config.fractions())
            .map(|(&length, fraction)| {
                let (samples, conditions): (Vec<Vec<f32>>, Vec<Vec<f32>>) = (0..64)
                    .map(|i| {
                        let row = |n: usize| (0..n).map(|j| ((i * 7 + j) as f32).sin()).collect();
                        (
                            row(sample_len(robot.as_ref(), length)),
                            row(condition_len(robot.as_ref(), &config.conditions)),
                        )
                    })
                    .unzip();
                let denoiser = config.denoiser(robot.as_ref(), length);
                let trainer = Trainer::new(denoiser, &samples, &conditions, 0).expect("a model");
                let wanted = (fraction * total as f64).round() as usize;
                (trainer.inference(), vec![conditions[0].clone(); wanted])
            })
            .collect();
        let t = config.model.steps;
        let mut step_counts: Vec<usize> =
            [t, 15, 10, 5, 3].into_iter().filter(|&s| s <= t).collect();
        step_counts.dedup();
        for steps in step_counts {
            let mut times: Vec<f64> = (0..25u64)
                .map(|draw| {
                    let clock = Instant::now();
                    for (model, conditions) in &models {
                        let mut rng = rng_for(draw, 0);
                        model
                            .sample_with_steps(conditions, Some(steps), &mut rng)
                            .expect("samples");
                    }
                    clock.elapsed().as_secs_f64()
                })
                .collect();
            times.sort_by(f64::total_cmp);
            println!(
                "| {name} | {} × {} | {t} | {total} | {steps} | {:.2} |",
                config.model.depth,
                config.model.hidden,
                times[times.len() / 2] * 1e3
            );
        }
    }
}
