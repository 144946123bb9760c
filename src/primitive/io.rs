//! Primitive libraries on disk: Parquet (columns `robot`, `length`, `states`, `actions`, `cost`;
//! states and actions as flattened row-major lists) and dynoplan's msgpack format
//! `{"data": [{"states": [[...]], "actions": [[...]]}]}`, chosen by the file extension.

use std::path::Path;

use polars::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Primitive, PrimitiveLibrary};
use crate::error::InputError;
use crate::files::write_atomic;
use crate::parquet_io::{Table, list_column, read_parquet, write_parquet};
use crate::robot::Robot;

#[derive(Serialize, Deserialize)]
struct MsgpackPrimitive {
    states: Vec<Vec<f64>>,
    actions: Vec<Vec<f64>>,
}

#[derive(Serialize, Deserialize)]
struct MsgpackLibrary {
    data: Vec<MsgpackPrimitive>,
}

fn is_msgpack(path: &Path) -> bool {
    matches!(
        path.extension().and_then(|e| e.to_str()),
        Some("msgpack" | "bin" | "mp")
    )
}

/// Writes a library atomically; `.msgpack`/`.bin` give dynoplan's format, anything else Parquet.
pub fn save_library(
    library: &PrimitiveLibrary,
    robot: &dyn Robot,
    path: &Path,
) -> Result<(), InputError> {
    if is_msgpack(path) {
        let data = library
            .primitives
            .iter()
            .map(|p| MsgpackPrimitive {
                states: p
                    .flat_states()
                    .chunks(robot.nx())
                    .map(<[f64]>::to_vec)
                    .collect(),
                actions: p
                    .flat_actions()
                    .chunks(robot.nu())
                    .map(<[f64]>::to_vec)
                    .collect(),
            })
            .collect();
        let bytes =
            rmp_serde::to_vec_named(&MsgpackLibrary { data }).map_err(|e| InputError::Syntax {
                file: path.display().to_string(),
                message: e.to_string(),
            })?;
        write_atomic(path, &bytes)
    } else {
        let frame = library_frame(library, robot).map_err(|e| InputError::Syntax {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
        write_parquet(frame, path)
    }
}

fn library_frame(library: &PrimitiveLibrary, robot: &dyn Robot) -> PolarsResult<DataFrame> {
    let n = library.len();
    let prims = &library.primitives;
    DataFrame::new(
        n,
        vec![
            Column::new("robot".into(), vec![library.robot.as_str(); n]),
            Column::new(
                "length".into(),
                prims.iter().map(|p| p.len() as u32).collect::<Vec<_>>(),
            ),
            list_column("states", prims, |p| p.flat_states()),
            list_column("actions", prims, |p| p.flat_actions()),
            Column::new(
                "cost".into(),
                prims.iter().map(|p| p.cost(robot.dt())).collect::<Vec<_>>(),
            ),
        ],
    )
}

/// Reads a library and checks it against `robot`: the robot name (Parquet), the vector lengths,
/// finite values, and that every primitive follows `step` (residual ≤ 1e-6); a primitive that
/// does not start at the origin is translated there.
pub fn load_library(path: &Path, robot: &dyn Robot) -> Result<PrimitiveLibrary, InputError> {
    let file = path.display().to_string();
    let rows: Vec<(Vec<f64>, Vec<f64>)> = if is_msgpack(path) {
        let bytes = std::fs::read(path).map_err(|e| InputError::io(path, e))?;
        let lib: MsgpackLibrary =
            rmp_serde::from_slice(&bytes).map_err(|e| InputError::Syntax {
                file: file.clone(),
                message: format!("not a dynoplan msgpack library: {e}"),
            })?;
        lib.data
            .into_iter()
            .map(|p| (p.states.concat(), p.actions.concat()))
            .collect()
    } else {
        let frame = read_parquet(path)?;
        let table = Table {
            frame: &frame,
            file: &file,
        };
        let robots = table
            .column("robot")?
            .str()
            .map_err(|e| InputError::field(&file, "robot", e.to_string()))?;
        if let Some(other) = robots.iter().flatten().find(|r| *r != robot.name()) {
            return Err(InputError::field(
                &file,
                "robot",
                format!(
                    "library is for '{other}', the problem's robot is '{}'",
                    robot.name()
                ),
            ));
        }
        table
            .lists("states")?
            .into_iter()
            .zip(table.lists("actions")?)
            .collect()
    };
    let (nx, nu) = (robot.nx(), robot.nu());
    let mut primitives = Vec::with_capacity(rows.len());
    for (i, (states, actions)) in rows.into_iter().enumerate() {
        let field = format!("primitive {i}");
        let steps = actions.len() / nu;
        if actions.is_empty() || actions.len() % nu != 0 || states.len() != (steps + 1) * nx {
            return Err(InputError::field(
                &file,
                field,
                format!(
                    "{} state values and {} action values do not fit {} (nx = {nx}, nu = {nu})",
                    states.len(),
                    actions.len(),
                    robot.name()
                ),
            ));
        }
        if states.iter().chain(&actions).any(|v| !v.is_finite()) {
            return Err(InputError::field(
                &file,
                field,
                "contains a non-finite value",
            ));
        }
        let mut p = Primitive::new(nx, nu, states, actions);
        if p.start()[0] != 0.0 || p.start()[1] != 0.0 {
            p = p.canonical(robot);
        }
        let error = p.dynamics_error(robot);
        if error > 1e-6 {
            return Err(InputError::field(
                &file,
                field,
                format!(
                    "does not follow the dynamics of {} (residual {error:.2e})",
                    robot.name()
                ),
            ));
        }
        primitives.push(p);
    }
    Ok(PrimitiveLibrary {
        robot: robot.name().to_string(),
        primitives,
    })
}
