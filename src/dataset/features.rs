//! State features: the non-translational part of a state as a learning-friendly vector (each
//! angle as its sine and cosine, other components as they are), and back.

use crate::robot::Robot;

/// Length of `state_features` for `robot`.
pub fn feature_len(robot: &dyn Robot) -> usize {
    (2..robot.nx())
        .map(|i| 1 + usize::from(robot.angle_indices().contains(&i)))
        .sum()
}

/// The non-translational components of `x`: angles as (sin, cos), the rest as they are.
pub fn state_features(robot: &dyn Robot, x: &[f64], out: &mut Vec<f64>) {
    for (i, &v) in x.iter().enumerate().take(robot.nx()).skip(2) {
        if robot.angle_indices().contains(&i) {
            out.push(v.sin());
            out.push(v.cos());
        } else {
            out.push(v);
        }
    }
}

/// Names of the features, e.g. `sin theta`, `cos theta`, `v`: for manifests and plots.
pub fn feature_names(robot: &dyn Robot) -> Vec<String> {
    let mut names = Vec::new();
    for (i, name) in robot.state_names().iter().enumerate().skip(2) {
        let short = name.split_whitespace().next().unwrap_or(name);
        if robot.angle_indices().contains(&i) {
            names.push(format!("sin {short}"));
            names.push(format!("cos {short}"));
        } else {
            names.push(short.to_string());
        }
    }
    names
}

/// The canonical state (position 0) whose features are `features`: angles by atan2, so any
/// (sin, cos) pair decodes, normalized or not.
pub fn decode_features(robot: &dyn Robot, features: &[f64], out: &mut [f64]) {
    out[0] = 0.0;
    out[1] = 0.0;
    let mut f = features.iter();
    for (i, slot) in out.iter_mut().enumerate().take(robot.nx()).skip(2) {
        *slot = if robot.angle_indices().contains(&i) {
            let (s, c) = (
                f.next().copied().unwrap_or(0.0),
                f.next().copied().unwrap_or(1.0),
            );
            s.atan2(c)
        } else {
            f.next().copied().unwrap_or(0.0)
        };
    }
}
