//! The duplicate grid of db-A*: which existing node lies within the merge radius of a new state.
//!
//! Nodes are bucketed by position in square cells as wide as the largest position difference that
//! can still be a duplicate, and by heading (the metric's first angle) in sectors as wide as the
//! largest heading difference that can, so a query looks at 3×3×3 cells only: a car's nodes crowd
//! the same positions at many headings, and a position-only grid made every query weigh hundreds
//! of them. The grid is dense over the map (a position outside it counts in the border cell, which
//! keeps neighbours neighbours), at most `MAX_CELLS` cells (larger maps get wider cells).
//!
//! Each cell keeps its nodes in insertion order, in chunks of a few positions that lie together
//! in memory: a query walks some forty nodes, and with one scattered entry per node (a linked
//! list) the walk was a chain of cache misses, about half of the search's own time on the car.
//! The cheap position test reads the chunk alone; only a node that passes it is handed, by id, to
//! the caller's full distance test.

use std::f64::consts::PI;

use crate::problem::Environment;
use crate::problem::grid::floor_cell;
use crate::robot::{MAX_NX, MetricTerm, Robot, wrap_angle};

use super::position_weight;

/// Most cells of a `DuplicateGrid` (two u32 each).
const MAX_CELLS: usize = 1 << 22;

/// Nodes per chunk: six positions and tags fill a chunk's two cache lines.
const CHUNK: usize = 6;

/// Up to `CHUNK` nodes of one cell, oldest first, and the cell's next chunk.
#[repr(align(64))]
#[derive(Clone, Copy)]
struct Chunk {
    x: [f64; CHUNK],
    y: [f64; CHUNK],
    /// Per node, its id shifted left by one, the low bit set for a goal node.
    tag: [u32; CHUNK],
    len: u32,
    /// The next chunk (index + 1; 0: none).
    next: u32,
}

/// Nodes bucketed by position and heading for db-A*'s duplicate query (see the module doc).
pub(super) struct DuplicateGrid {
    cell: f64,
    /// The cell coordinates of the map's min corner.
    origin: [f64; 2],
    /// Cells along x and y, and the heading's sectors over [−π, π) (1: not bucketed).
    columns: usize,
    rows: usize,
    sectors: usize,
    /// The heading's state component.
    heading: usize,
    /// Per cell, its first and last chunk (index + 1; 0: empty).
    first: Vec<u32>,
    last: Vec<u32>,
    chunks: Vec<Chunk>,
}

impl DuplicateGrid {
    /// A grid over `env`'s map for duplicates within `radius` of `robot`'s distance.
    pub(super) fn new(robot: &dyn Robot, env: &Environment, radius: f64) -> Self {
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
            > MAX_CELLS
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
            chunks: Vec::new(),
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

    /// Adds node `id` (a goal node or not) at state `s`; ids must grow from one insert to the
    /// next, as the search's node ids do, and stay below 2³¹ (the tag's low bit is the goal
    /// flag; a search holds at most `max_expansions · max_new_nodes` nodes, 1.3·10⁸ by default).
    pub(super) fn insert(&mut self, s: &[f64; MAX_NX], id: u32, goal: bool) {
        debug_assert!(id < 1 << 31, "node id {id} does not fit a tag");
        let (x, y, a) = self.coordinates(s);
        let c = self.index(x, y, a);
        let tail = self.last[c];
        if tail == 0 || self.chunks[tail as usize - 1].len as usize == CHUNK {
            self.chunks.push(Chunk {
                x: [0.0; CHUNK],
                y: [0.0; CHUNK],
                tag: [0; CHUNK],
                len: 0,
                next: 0,
            });
            let new = self.chunks.len() as u32;
            match tail {
                0 => self.first[c] = new,
                t => self.chunks[t as usize - 1].next = new,
            }
            self.last[c] = new;
        }
        let chunk = &mut self.chunks[self.last[c] as usize - 1];
        let j = chunk.len as usize;
        chunk.x[j] = s[0];
        chunk.y[j] = s[1];
        chunk.tag[j] = id << 1 | u32::from(goal);
        chunk.len += 1;
    }

    /// The first node of the same kind (goal or not) near `s` for which `close` (given its id)
    /// holds, in the order of a position-only grid: position cells in turn, the oldest node first
    /// within one. A cheap position test comes first.
    pub(super) fn find(&self, s: &[f64], goal: bool, close: impl Fn(u32) -> bool) -> Option<u32> {
        let (x, y, a) = self.coordinates(s);
        let n = self.sectors;
        let around = [(a + n - 1) % n, a, (a + 1) % n];
        let sectors = if n == 1 { &around[1..2] } else { &around[..] };
        let reach2 = self.cell * self.cell;
        let kind = u32::from(goal);
        let near = |c: usize, n: usize| c.saturating_sub(1)..=(c + 1).min(n - 1);
        for cx in near(x, self.columns) {
            for cy in near(y, self.rows) {
                let mut first: Option<u32> = None;
                for &ca in sectors {
                    let mut k = self.first[self.index(cx, cy, ca)];
                    'chain: while k != 0 {
                        let chunk = &self.chunks[k as usize - 1];
                        for j in 0..chunk.len as usize {
                            let id = chunk.tag[j] >> 1;
                            if first.is_some_and(|f| id >= f) {
                                break 'chain;
                            }
                            let (ex, ey) = (chunk.x[j] - s[0], chunk.y[j] - s[1]);
                            if chunk.tag[j] & 1 == kind && ex * ex + ey * ey <= reach2 && close(id)
                            {
                                first = Some(id);
                                break 'chain;
                            }
                        }
                        k = chunk.next;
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
            assert!(
                grid.chunks.iter().any(|c| c.next != 0),
                "{name}: some cell holds more than one chunk"
            );
            let close = |a: &[f64], b: &[f64]| robot.distance(a, b) <= radius;
            for _ in 0..500 {
                let q = sample(&mut rng);
                let goal = rng.random_bool(0.1);
                let found = grid.find(&q[..nx], goal, |id| {
                    close(&nodes[id as usize].0[..nx], &q[..nx])
                });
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
