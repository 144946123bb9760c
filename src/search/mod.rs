//! db-A*: discontinuity-bounded A* over motion primitives (DESIGN.md, "db-A* (search)").
//!
//! A primitive applies at node x when its canonical start is within α·δ of canon(x); it is
//! translated to x's position, each of its states is checked against the bounds and the obstacles,
//! and the jump costs `lower_bound_time`. Nodes within (1−α)·δ of an existing node are merged
//! (re-parented when cheaper). The goal is reached within δ, at a node or inside a primitive.

mod duplicates;
mod heuristic;
mod index;

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::Instant;

pub use heuristic::RoadmapHeuristic;
pub use index::StateIndex;

use duplicates::DuplicateGrid;

use rand::seq::SliceRandom;
use serde::Serialize;

use crate::primitive::PrimitiveLibrary;
use crate::problem::Problem;
use crate::robot::{MAX_NX, MetricTerm, Robot, lower_bound_time, within_distance};

/// Parameters of one db-A* search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchParams {
    /// Discontinuity bound δ (robot distance).
    pub delta: f64,
    /// Share α of δ spent on applicability; (1−α)·δ is the duplicate radius.
    pub alpha: f64,
    /// Prune nodes whose f exceeds this (the best cost found so far, s).
    pub c_max: f64,
    /// Most new nodes one expansion may add (branching cap).
    pub max_new_nodes: usize,
    /// Weight w of the heuristic in f = g + w·h: 1 is A* (optimal over the primitive graph);
    /// larger values find a first solution sooner at a higher cost (weighted A*, cost ≤ w·optimal).
    pub heuristic_weight: f64,
    /// Most applicable primitives tried per expansion (a random subset, after the shuffle), like
    /// dynoplan's branching limit: it bounds the work per expansion, which otherwise grows with the
    /// library (≈ 160 applicable primitives of 1000 at δ = 0.5); the first solution costs more,
    /// and the planner's later iterations (c_max) improve it.
    pub max_candidates: usize,
    /// Stop after this many expansions.
    pub max_expansions: usize,
    /// Stop after this much wall time (s).
    pub time_limit_s: f64,
}

impl Default for SearchParams {
    fn default() -> Self {
        SearchParams {
            delta: 0.5,
            alpha: 0.5,
            c_max: f64::INFINITY,
            max_new_nodes: 64,
            heuristic_weight: 1.0,
            max_candidates: 10,
            max_expansions: 2_000_000,
            time_limit_s: 10.0,
        }
    }
}

/// Counters of one search.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct SearchStats {
    /// Nodes taken from the open list and expanded.
    pub expansions: usize,
    /// Nodes created (the start included).
    pub nodes: usize,
    /// States checked against the obstacles.
    pub collision_checks: usize,
    /// Radius queries (primitive index and duplicate detection).
    pub nn_queries: usize,
    /// Wall time (s).
    pub time_s: f64,
    /// Whether the search stopped at its budget of expansions (`SearchParams::max_expansions`)
    /// rather than by running out of nodes or time.
    pub out_of_expansions: bool,
}

impl SearchStats {
    /// Expansions per second.
    pub fn expansions_per_s(&self) -> f64 {
        self.expansions as f64 / self.time_s.max(1e-9)
    }
}

/// A δ-bounded trajectory: primitives laid end to end, each translated to where the previous one
/// ended, so that `step(x_k, u_k)` is x_{k+1} except at the joints, where they differ by a jump.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchSolution {
    /// States x₀..x_K.
    pub states: Vec<Vec<f64>>,
    /// Controls u₀..u_{K−1}.
    pub actions: Vec<Vec<f64>>,
    /// g of the goal: actions·dt plus the jump prices (s).
    pub cost: f64,
}

/// What a search returns: a solution if one was found within the limits, and counters.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchOutcome {
    /// The trajectory, or None ("no solution" within the limits).
    pub solution: Option<SearchSolution>,
    /// Counters.
    pub stats: SearchStats,
}

#[derive(Debug, Clone, Copy)]
struct Node {
    state: [f64; MAX_NX],
    g: f64,
    parent: u32,
    /// Primitive that led here (u32::MAX at the start) and how many of its actions were used.
    primitive: u32,
    steps: u32,
    closed: bool,
    goal: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    f: f64,
    g: f64,
    node: u32,
}

impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on f, ties to the larger g (deeper nodes first).
        other.f.total_cmp(&self.f).then(self.g.total_cmp(&other.g))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The weight of the position in `robot`'s distance (1 if it has no position term).
fn position_weight(robot: &dyn Robot) -> f64 {
    robot
        .metric()
        .iter()
        .find_map(|t| match t {
            MetricTerm::Position { weight, .. } => Some(*weight),
            _ => None,
        })
        .unwrap_or(1.0)
}

/// Index over the primitives' canonical starts, built once per library.
pub fn primitive_index(problem: &Problem, library: &PrimitiveLibrary) -> StateIndex {
    let nx = problem.robot.nx();
    StateIndex::new(
        problem.robot.as_ref(),
        library.primitives.iter().map(|p| {
            let mut s = [0.0; MAX_NX];
            s[..nx].copy_from_slice(p.start());
            s
        }),
    )
}

/// Runs db-A* on `problem` with `library` (indexed by `index`) and `problem`'s `roadmap`
/// heuristic, shuffling applicable primitives with `rng`.
pub fn search(
    problem: &Problem,
    library: &PrimitiveLibrary,
    index: &StateIndex,
    roadmap: &RoadmapHeuristic,
    params: &SearchParams,
    rng: &mut impl rand::Rng,
) -> SearchOutcome {
    let world = problem.world();
    let clock = Instant::now();
    let robot = problem.robot.as_ref();
    let (nx, dt) = (robot.nx(), robot.dt());
    let delta = params.delta;
    let merge_radius = (1.0 - params.alpha) * delta;
    let apply_radius = params.alpha * delta;
    let position_weight = position_weight(robot);
    let metric = robot.metric();
    let mut grid = DuplicateGrid::new(robot, problem.environment(), merge_radius);
    let heuristic =
        |s: &[f64]| lower_bound_time(metric, s, &problem.goal).max(roadmap.time_to_goal(s));

    // Farthest any primitive moves from its start (m): bounds where the goal can be met.
    let max_reach = library
        .primitives
        .iter()
        .flat_map(|p| (0..=p.len()).map(move |k| p.state(k)[0].hypot(p.state(k)[1])))
        .fold(0.0, f64::max);
    let mut stats = SearchStats::default();
    let mut nodes: Vec<Node> = Vec::new();
    let mut open = BinaryHeap::new();
    let mut start = [0.0; MAX_NX];
    start[..nx].copy_from_slice(&problem.start);
    nodes.push(Node {
        state: start,
        g: 0.0,
        parent: u32::MAX,
        primitive: u32::MAX,
        steps: 0,
        closed: false,
        goal: false,
    });
    grid.insert(&start, 0, false);
    open.push(Open {
        f: params.heuristic_weight * heuristic(&start[..nx]),
        g: 0.0,
        node: 0,
    });

    let mut candidates: Vec<u32> = Vec::with_capacity(library.len());
    let mut canonical = [0.0; MAX_NX];
    let mut moved = [0.0; MAX_NX];
    let mut outcome_goal = None;

    while let Some(Open { g, node: id, .. }) = open.pop() {
        let node = nodes[id as usize];
        if node.closed || g > node.g {
            continue;
        }
        if node.goal || within_distance(metric, &node.state[..nx], &problem.goal, delta) {
            outcome_goal = Some(id);
            break;
        }
        nodes[id as usize].closed = true;
        stats.expansions += 1;
        if stats.expansions >= params.max_expansions {
            stats.out_of_expansions = true;
            break;
        }
        if stats.expansions % 64 == 0 && clock.elapsed().as_secs_f64() > params.time_limit_s {
            break;
        }
        let x = &node.state[..nx];
        canonical[..nx].copy_from_slice(x);
        robot.canonicalize(&mut canonical[..nx]);
        candidates.clear();
        stats.nn_queries += 1;
        index.for_each_within(&canonical[..nx], apply_radius, |i| candidates.push(i));
        let tried = params.max_candidates.min(candidates.len());
        let (chosen, _) = candidates.partial_shuffle(rng, tried);
        let offset = [x[0], x[1]];
        // No primitive state can be within δ of the goal when the position alone is too far.
        let to_goal = (x[0] - problem.goal[0]).hypot(x[1] - problem.goal[1]);
        let goal_in_reach = position_weight * (to_goal - max_reach) <= delta;
        let mut added = 0;
        for &m in chosen.iter() {
            if added >= params.max_new_nodes {
                break;
            }
            let prim = &library.primitives[m as usize];
            moved[..nx].copy_from_slice(prim.start());
            robot.translate(&mut moved[..nx], offset);
            let g_base = node.g + lower_bound_time(metric, x, &moved[..nx]);
            // The goal inside the primitive (distances only) decides where it ends.
            let mut reached = prim.len();
            let mut goal_inside = false;
            if goal_in_reach {
                for k in 1..=prim.len() {
                    moved[..nx].copy_from_slice(prim.state(k));
                    robot.translate(&mut moved[..nx], offset);
                    if within_distance(metric, &moved[..nx], &problem.goal, delta) {
                        (reached, goal_inside) = (k, true);
                        break;
                    }
                }
            }
            let mut state = [0.0; MAX_NX];
            state[..nx].copy_from_slice(prim.state(reached));
            robot.translate(&mut state[..nx], offset);
            let g_new = g_base + reached as f64 * dt;
            let h_new = if goal_inside {
                0.0
            } else {
                heuristic(&state[..nx])
            };
            if g_new + h_new > params.c_max {
                continue;
            }
            // Duplicate detection within (1−α)·δ, before paying for collision checks.
            stats.nn_queries += 1;
            let duplicate = grid.find(&state[..nx], goal_inside, |other| {
                let o = &nodes[other as usize].state[..nx];
                within_distance(metric, o, &state[..nx], merge_radius)
            });
            if let Some(other) = duplicate
                && (nodes[other as usize].g <= g_new || nodes[other as usize].closed)
            {
                continue;
            }
            // Bounds and collisions of every state the primitive visits, its translated start
            // included (it differs from the node by the jump).
            let free = (0..=reached).all(|k| {
                moved[..nx].copy_from_slice(prim.state(k));
                robot.translate(&mut moved[..nx], offset);
                stats.collision_checks += 1;
                problem.state_violation(&moved[..nx]) <= 0.0 && world.is_free(robot, &moved[..nx])
            });
            if !free {
                continue;
            }
            let new = Node {
                state,
                g: g_new,
                parent: id,
                primitive: m,
                steps: reached as u32,
                closed: false,
                goal: goal_inside,
            };
            let target = match duplicate {
                Some(other) => {
                    let o = &mut nodes[other as usize];
                    *o = Node {
                        state: o.state,
                        ..new
                    };
                    other
                }
                None => {
                    nodes.push(new);
                    let nid = (nodes.len() - 1) as u32;
                    grid.insert(&state, nid, goal_inside);
                    nid
                }
            };
            added += 1;
            open.push(Open {
                f: g_new + params.heuristic_weight * h_new,
                g: g_new,
                node: target,
            });
        }
    }
    stats.nodes = nodes.len();
    stats.time_s = clock.elapsed().as_secs_f64();
    let solution = outcome_goal.map(|goal| extract(problem, library, &nodes, goal));
    SearchOutcome { solution, stats }
}

/// Walks back from the goal node and lays the primitives end to end.
fn extract(
    problem: &Problem,
    library: &PrimitiveLibrary,
    nodes: &[Node],
    goal: u32,
) -> SearchSolution {
    let robot = problem.robot.as_ref();
    let mut chain = Vec::new();
    let mut id = goal;
    while nodes[id as usize].parent != u32::MAX {
        chain.push(id);
        id = nodes[id as usize].parent;
    }
    chain.reverse();
    let mut states: Vec<Vec<f64>> = Vec::new();
    let mut actions: Vec<Vec<f64>> = Vec::new();
    if chain.is_empty() {
        states.push(problem.start.clone());
    }
    for (i, &nid) in chain.iter().enumerate() {
        let node = &nodes[nid as usize];
        let parent = &nodes[node.parent as usize];
        let prim = &library.primitives[node.primitive as usize];
        let offset = [parent.state[0], parent.state[1]];
        let last = i + 1 == chain.len();
        let upto = if last {
            node.steps as usize
        } else {
            node.steps as usize - 1
        };
        for k in 0..=upto {
            let mut s = prim.state(k).to_vec();
            robot.translate(&mut s, offset);
            states.push(s);
        }
        for k in 0..node.steps as usize {
            actions.push(prim.action(k).to_vec());
        }
    }
    SearchSolution {
        states,
        actions,
        cost: nodes[goal as usize].g,
    }
}
