//! Motion primitives: short trajectories that satisfy the robot's `step` exactly, stored in
//! canonical form (start position at the origin) and applied at a search node by translation.

mod bvp;
mod generate;
mod io;

pub use bvp::{BvpConfig, BvpReport, bvp_library};
pub use generate::{
    RolloutConfig, baseline_library, baseline_set, order_by_dispersion, random_canonical_state,
    rollout_library,
};
pub use io::{load_library, save_library};

use rand::RngExt;

use crate::robot::{MAX_NX, Robot};

/// One primitive: states s₀..s_L (row-major, `nx` each) and actions u₀..u_{L−1} (`nu` each).
#[derive(Debug, Clone, PartialEq)]
pub struct Primitive {
    nx: usize,
    nu: usize,
    states: Vec<f64>,
    actions: Vec<f64>,
}

impl Primitive {
    /// A primitive from flattened states and actions; the caller guarantees the lengths.
    pub fn new(nx: usize, nu: usize, states: Vec<f64>, actions: Vec<f64>) -> Primitive {
        debug_assert_eq!(states.len() / nx, actions.len() / nu + 1);
        Primitive {
            nx,
            nu,
            states,
            actions,
        }
    }

    /// Number of actions L (the primitive lasts L·dt seconds).
    pub fn len(&self) -> usize {
        self.actions.len() / self.nu
    }

    /// True for a primitive without actions.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// State s_k.
    pub fn state(&self, k: usize) -> &[f64] {
        &self.states[k * self.nx..(k + 1) * self.nx]
    }

    /// Action u_k.
    pub fn action(&self, k: usize) -> &[f64] {
        &self.actions[k * self.nu..(k + 1) * self.nu]
    }

    /// The first state (canonical: position 0).
    pub fn start(&self) -> &[f64] {
        self.state(0)
    }

    /// The last state.
    pub fn end(&self) -> &[f64] {
        self.state(self.len())
    }

    /// All states, flattened.
    pub fn flat_states(&self) -> &[f64] {
        &self.states
    }

    /// All actions, flattened.
    pub fn flat_actions(&self) -> &[f64] {
        &self.actions
    }

    /// Cost (s) = L·dt.
    pub fn cost(&self, dt: f64) -> f64 {
        self.len() as f64 * dt
    }

    /// The same motion translated so that it starts at the origin (canonical).
    pub fn canonical(mut self, robot: &dyn Robot) -> Primitive {
        let origin = [self.states[0], self.states[1]];
        for s in self.states.chunks_mut(self.nx) {
            robot.translate(s, [-origin[0], -origin[1]]);
        }
        self
    }

    /// The same primitive with its states recomputed by rolling its actions out from its start, so
    /// that it satisfies `step` exactly (for pieces cut from optimized trajectories).
    pub fn rolled_out(mut self, robot: &dyn Robot) -> Primitive {
        let nx = self.nx;
        for k in 0..self.len() {
            let (done, rest) = self.states.split_at_mut((k + 1) * nx);
            robot.step(
                &done[k * nx..],
                &self.actions[k * self.nu..(k + 1) * self.nu],
                &mut rest[..nx],
            );
        }
        self
    }

    /// The largest deviation |step(s_k, u_k) − s_{k+1}| over components (angles on the circle):
    /// 0 up to rounding for a valid primitive.
    pub fn dynamics_error(&self, robot: &dyn Robot) -> f64 {
        let mut next = [0.0; MAX_NX];
        let nx = self.nx;
        (0..self.len())
            .map(|k| {
                robot.step(self.state(k), self.action(k), &mut next[..nx]);
                (0..nx)
                    .map(|i| {
                        let d = next[i] - self.state(k + 1)[i];
                        if robot.angle_indices().contains(&i) {
                            crate::robot::wrap_angle(d).abs()
                        } else {
                            d.abs()
                        }
                    })
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
    }
}

/// Cuts a trajectory (flattened states x₀..x_K and actions) into consecutive pieces of
/// `min_len..=max_len` actions (random lengths, the last piece may be shorter than drawn but not
/// shorter than `min_len`), each re-canonicalized so that it starts at the origin.
pub fn cut_into_pieces(
    robot: &dyn Robot,
    states: &[f64],
    actions: &[f64],
    min_len: usize,
    max_len: usize,
    rng: &mut impl rand::Rng,
) -> Vec<Primitive> {
    let (nx, nu) = (robot.nx(), robot.nu());
    let steps = actions.len() / nu;
    let mut pieces = Vec::new();
    let mut k = 0;
    while steps - k >= min_len {
        let len = rng.random_range(min_len..=max_len).min(steps - k);
        let piece_states = states[k * nx..(k + len + 1) * nx].to_vec();
        let piece_actions = actions[k * nu..(k + len) * nu].to_vec();
        pieces.push(Primitive::new(nx, nu, piece_states, piece_actions).canonical(robot));
        k += len;
    }
    pieces
}

/// A set of primitives for one robot.
#[derive(Debug, Clone, PartialEq)]
pub struct PrimitiveLibrary {
    /// dynobench type name of the robot.
    pub robot: String,
    /// The primitives, in coverage order (any prefix covers the space well).
    pub primitives: Vec<Primitive>,
}

impl PrimitiveLibrary {
    /// Number of primitives.
    pub fn len(&self) -> usize {
        self.primitives.len()
    }

    /// True when there are no primitives.
    pub fn is_empty(&self) -> bool {
        self.primitives.is_empty()
    }

    /// The first `n` primitives (all of them if there are fewer).
    pub fn prefix(&self, n: usize) -> PrimitiveLibrary {
        PrimitiveLibrary {
            robot: self.robot.clone(),
            primitives: self.primitives[..n.min(self.len())].to_vec(),
        }
    }
}
