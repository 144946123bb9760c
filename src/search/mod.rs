//! db-A*: discontinuity-bounded A* over motion primitives (DESIGN.md, "db-A* (search)").
//!
//! A primitive applies at node x when its canonical start is within α·δ of canon(x); it is
//! translated to x's position, each of its states is checked against the bounds and the obstacles,
//! and the jump costs `lower_bound_time`. Nodes within (1−α)·δ of an existing node are merged
//! (re-parented when cheaper). The goal is reached within δ, at a node or inside a primitive.

mod heuristic;
mod index;

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::f64::consts::PI;
use std::time::Instant;

pub use heuristic::RoadmapHeuristic;
pub use index::StateIndex;

use rand::seq::SliceRandom;
use serde::Serialize;

use crate::primitive::PrimitiveLibrary;
use crate::problem::grid::floor_cell;
use crate::problem::{Environment, Problem};
use crate::robot::{MAX_NX, MetricTerm, Robot, lower_bound_time, within_distance, wrap_angle};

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

/// Nodes bucketed by position in square cells as wide as the largest position difference that
/// can still be a duplicate, and by heading (the metric's first angle) in sectors as wide as the
/// largest heading difference that can, so a duplicate query looks at 3×3×3 cells only: a car's
/// nodes crowd the same positions at many headings, and a position-only grid made every query
/// weigh hundreds of them. Dense over the map (a position outside it counts in the border cell,
/// which keeps neighbours neighbours), each cell a list of entries in insertion order; an entry
/// keeps a copy of its node's state (which a re-parented node keeps), so a query reads the grid
/// alone. At most `MAX_DUPLICATE_CELLS` cells: larger maps get wider cells.
struct DuplicateGrid {
    cell: f64,
    /// The cell coordinates of the map's min corner.
    origin: [f64; 2],
    /// Cells along x and y, and the heading's sectors over [−π, π) (1: not bucketed).
    columns: usize,
    rows: usize,
    sectors: usize,
    /// The heading's state component.
    heading: usize,
    /// Per cell, its first and last entry (index + 1; 0: empty).
    first: Vec<u32>,
    last: Vec<u32>,
    entries: Vec<DuplicateEntry>,
}

/// Most cells of a `DuplicateGrid` (two u32 each).
const MAX_DUPLICATE_CELLS: usize = 1 << 22;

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

/// A node in the duplicate grid: its id, whether it is a goal node, its state, and the next
/// entry of its cell (index + 1; 0: none).
struct DuplicateEntry {
    id: u32,
    goal: bool,
    next: u32,
    state: [f64; MAX_NX],
}

impl DuplicateGrid {
    /// A grid over `env`'s map for duplicates within `radius` of `robot`'s distance.
    fn new(robot: &dyn Robot, env: &Environment, radius: f64) -> Self {
        let (heading, mut sectors) = robot
            .metric()
            .iter()
            .find_map(|t| match *t {
                MetricTerm::Angle { index, weight, .. } if weight > 0.0 => {
                    // Sectors at least radius / weight wide; fewer than 3 would not be neighbours.
                    let n = (2.0 * PI * weight / radius).floor();
                    Some((index, if n >= 3.0 { n.min(64.0) as usize } else { 1 }))
                }
                _ => None,
            })
            .unwrap_or((0, 1));
        let mut cell = (radius / position_weight(robot)).max(1e-3);
        // Cells of the grid anchored at the world origin, where the position-only grid had them
        // (so that a query answers with the same node): the map's from its min to its max.
        let span = |cell: f64, i: usize| {
            let cells = floor_cell(env.max[i], cell) - floor_cell(env.min[i], cell);
            (cells.max(0.0) as usize).saturating_add(1)
        };
        while span(cell, 0)
            .saturating_mul(span(cell, 1))
            .saturating_mul(sectors)
            > MAX_DUPLICATE_CELLS
        {
            if sectors > 1 {
                sectors = 1;
            } else {
                cell *= 2.0;
            }
        }
        let (columns, rows) = (span(cell, 0), span(cell, 1));
        let cells = columns * rows * sectors;
        DuplicateGrid {
            cell,
            origin: env.min.map(|m| floor_cell(m, cell)),
            columns,
            rows,
            sectors,
            heading,
            first: vec![0; cells],
            last: vec![0; cells],
            entries: Vec::new(),
        }
    }

    /// The cell coordinates of `s` (clamped to the map).
    fn coordinates(&self, s: &[f64]) -> (usize, usize, usize) {
        let along = |v: f64, o: f64, n: usize| {
            ((floor_cell(v, self.cell) - o).max(0.0) as usize).min(n - 1)
        };
        let sector = if self.sectors == 1 {
            0
        } else {
            let unit = (wrap_angle(s[self.heading]) + PI) / (2.0 * PI);
            ((unit * self.sectors as f64).floor().max(0.0) as usize).min(self.sectors - 1)
        };
        (
            along(s[0], self.origin[0], self.columns),
            along(s[1], self.origin[1], self.rows),
            sector,
        )
    }

    fn index(&self, x: usize, y: usize, a: usize) -> usize {
        (y * self.columns + x) * self.sectors + a
    }

    fn insert(&mut self, s: &[f64; MAX_NX], id: u32, goal: bool) {
        let (x, y, a) = self.coordinates(s);
        let c = self.index(x, y, a);
        self.entries.push(DuplicateEntry {
            id,
            goal,
            next: 0,
            state: *s,
        });
        let e = self.entries.len() as u32;
        match self.last[c] {
            0 => self.first[c] = e,
            tail => self.entries[tail as usize - 1].next = e,
        }
        self.last[c] = e;
    }

    /// The first node of the same kind (goal or not) near `s` for which `close` holds, in the
    /// order of a position-only grid: position cells in turn, the oldest node first within
    /// one (ids grow along each cell's list). A cheap position test comes first.
    fn find(&self, s: &[f64], goal: bool, close: impl Fn(&[f64]) -> bool) -> Option<u32> {
        let (x, y, a) = self.coordinates(s);
        let n = self.sectors;
        let around = [(a + n - 1) % n, a, (a + 1) % n];
        let sectors = if n == 1 { &around[1..2] } else { &around[..] };
        let reach2 = self.cell * self.cell;
        let near = |c: usize, n: usize| c.saturating_sub(1)..=(c + 1).min(n - 1);
        for cx in near(x, self.columns) {
            for cy in near(y, self.rows) {
                let mut first: Option<u32> = None;
                for &ca in sectors {
                    let mut e = self.first[self.index(cx, cy, ca)];
                    while e != 0 {
                        let o = &self.entries[e as usize - 1];
                        if first.is_some_and(|f| o.id >= f) {
                            break;
                        }
                        let (ex, ey) = (o.state[0] - s[0], o.state[1] - s[1]);
                        if o.goal == goal
                            && ex * ex + ey * ey <= reach2
                            && close(&o.state[..s.len()])
                        {
                            first = Some(o.id);
                            break;
                        }
                        e = o.next;
                    }
                }
                if first.is_some() {
                    return first;
                }
            }
        }
        None
    }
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

/// Runs db-A* on `problem` with `library` (indexed by `index`), shuffling applicable primitives
/// with `rng`.
pub fn search(
    problem: &Problem,
    library: &PrimitiveLibrary,
    index: &StateIndex,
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
    let env = &problem.environment();
    let roadmap = RoadmapHeuristic::new(
        problem,
        (env.max[0] - env.min[0]).max(env.max[1] - env.min[1]) / 200.0,
    );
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
            let duplicate = grid.find(&state[..nx], goal_inside, |o| {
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

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::robot::robot_by_name;

    /// A duplicate query finds a node exactly when a scan of all nodes finds one within the
    /// radius (of the same kind), across the heading's seam at ±π and for positions off the
    /// map (whose corner is off the origin), and the one it returns is within the radius.
    #[test]
    fn duplicate_queries_agree_with_a_scan_across_the_seam_and_off_the_map() {
        for name in ["unicycle1_v0", "unicycle2_v0", "car1_v0"] {
            let robot = robot_by_name(name).unwrap();
            let nx = robot.nx();
            let env = Environment {
                min: [-1.3, 0.7],
                max: [1.7, 2.7],
                obstacles: Vec::new(),
            };
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
            let sample = |rng: &mut rand_chacha::ChaCha8Rng| {
                let mut s = [0.0; MAX_NX];
                s[0] = rng.random_range(-1.6..2.0);
                s[1] = rng.random_range(0.4..3.0);
                for v in &mut s[2..nx] {
                    *v = rng.random_range(-PI..PI);
                }
                if rng.random_bool(0.3) {
                    s[2] = if rng.random_bool(0.5) { 3.13 } else { -3.13 };
                }
                s
            };
            let radius = 0.3;
            let mut grid = DuplicateGrid::new(robot.as_ref(), &env, radius);
            assert!(grid.sectors >= 3, "{name}: the heading is bucketed");
            let mut nodes: Vec<([f64; MAX_NX], bool)> = Vec::new();
            for id in 0..3000 {
                let s = sample(&mut rng);
                let goal = rng.random_bool(0.1);
                grid.insert(&s, id, goal);
                nodes.push((s, goal));
            }
            let close = |a: &[f64], b: &[f64]| robot.distance(a, b) <= radius;
            for _ in 0..500 {
                let q = sample(&mut rng);
                let goal = rng.random_bool(0.1);
                let found = grid.find(&q[..nx], goal, |o| close(o, &q[..nx]));
                let any = nodes
                    .iter()
                    .any(|(s, g)| *g == goal && close(&s[..nx], &q[..nx]));
                assert_eq!(found.is_some(), any, "{name} q={q:?}");
                if let Some(id) = found {
                    let (s, g) = nodes[id as usize];
                    assert!(g == goal && close(&s[..nx], &q[..nx]), "{name}");
                }
            }
        }
    }
}
