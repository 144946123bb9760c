//! One function per CLI command, each with its options as one `clap::Args` struct (every flag
//! defined once, its doc comment the `--help`): load the inputs, do the work in the library,
//! report. `main.rs` only parses and dispatches.

mod check;
mod corpus;
mod instances;
mod jobs;
mod plan;
mod primitives;
mod render;

pub use check::{CheckArgs, check};
pub use corpus::{CorpusArgs, corpus};
pub use instances::{InstancesArgs, instances};
pub use jobs::{
    DatasetAction, DatasetArgs, JobArgs, QuickstartArgs, TrainArgs, bench, dataset, quickstart,
    train, tune,
};
pub use plan::{PlanArgs, plan};
pub use primitives::{PrimitiveMethod, PrimitivesArgs, primitives};
pub use render::{RenderArgs, render_problem};

/// Each top-level field of `value` (a struct of defaults) with its value as TOML, for the
/// `[default: …]` of the flag of the same name; arrays print as `A,B`, the flags' syntax.
pub fn field_defaults(value: &impl serde::Serialize) -> Vec<(String, String)> {
    let Ok(table) = toml::Table::try_from(value) else {
        return Vec::new();
    };
    table
        .into_iter()
        .map(|(key, value)| {
            let text = match value {
                toml::Value::Array(items) => items
                    .iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(","),
                other => other.to_string(),
            };
            (key, text)
        })
        .collect()
}

/// Each planner field's default for every robot, for `plan`'s `--help`: one value where all
/// robots agree, else `100 (unicycle1_v0), 200 (unicycle2_v0), …`.
pub fn planner_defaults() -> Vec<(String, String)> {
    let per_robot: Vec<(&str, Vec<(String, String)>)> = crate::robot::robot_names()
        .into_iter()
        .filter_map(|r| Some((r, field_defaults(&crate::planner::default_params(r).ok()?))))
        .collect();
    let Some((_, first)) = per_robot.first() else {
        return Vec::new();
    };
    first
        .iter()
        .map(|(key, _)| {
            let values: Vec<(&str, &String)> = per_robot
                .iter()
                .filter_map(|(r, fields)| Some((*r, &fields.iter().find(|(k, _)| k == key)?.1)))
                .collect();
            let text = if values.iter().all(|(_, v)| *v == values[0].1) {
                values[0].1.clone()
            } else {
                let each: Vec<String> = values.iter().map(|(r, v)| format!("{v} ({r})")).collect();
                each.join(", ")
            };
            (key.clone(), text)
        })
        .collect()
}
