//! An admissible obstacle-aware heuristic: the shortest path of a point from the goal around the
//! obstacles, on a grid (Dijkstra), turned into a lower bound on the time to the goal.
//!
//! Why it is (up to grid effects) a lower bound: a cell is blocked only if an obstacle covers it
//! entirely, and the robot's position (inside its own footprint) never enters an obstacle, so
//! every real path of the position runs through free cells; the 8-connected grid distance is
//! shrunk by its worst-case excess over a straight line (1 / cos(π/8)) and by two cell diagonals
//! for the ends. The tests check it against the time left along every reference solution. On open
//! maps it adds nothing to `lower_bound_time`; around walls (bugtrap) it guides the search out of
//! the trap instead of into it.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::problem::Problem;
use crate::robot::MetricTerm;

/// Worst-case ratio of an 8-connected grid path to the straight line it approximates.
const OCTILE_EXCESS: f64 = 1.082_392_200_292_394; // 1 / cos(π/8)

/// Lower bounds on the time (s) from any position to the goal, per grid cell.
#[derive(Debug, Clone)]
pub struct RoadmapHeuristic {
    origin: [f64; 2],
    cell: f64,
    dims: [usize; 2],
    /// Grid distance (m) from the goal's cell; ∞ where unreachable or blocked.
    distance: Vec<f64>,
    /// Max position rate (m/s).
    max_speed: f64,
}

#[derive(PartialEq)]
struct Entry(f64, usize);
impl Eq for Entry {}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0)
    }
}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl RoadmapHeuristic {
    /// Builds the grid (cells of `cell` m) over the map and runs Dijkstra from the goal.
    pub fn new(problem: &Problem, cell: f64) -> RoadmapHeuristic {
        let env = &problem.environment;
        let dims = [
            ((env.max[0] - env.min[0]) / cell).ceil().max(1.0) as usize,
            ((env.max[1] - env.min[1]) / cell).ceil().max(1.0) as usize,
        ];
        // A cell is blocked when one obstacle covers it entirely.
        let mut blocked = vec![false; dims[0] * dims[1]];
        for o in &env.obstacles {
            let (h0, h1) = (0.5 * o.size[0], 0.5 * o.size[1]);
            let first = |lo: f64, k: usize| ((lo - env.min[k]) / cell).ceil().max(0.0) as usize;
            let end = |hi: f64, k: usize| {
                (((hi - env.min[k]) / cell).floor().max(0.0) as usize).min(dims[k])
            };
            let (x0, x1) = (first(o.center[0] - h0, 0), end(o.center[0] + h0, 0));
            let (y0, y1) = (first(o.center[1] - h1, 1), end(o.center[1] + h1, 1));
            for cy in y0..y1 {
                for cx in x0..x1 {
                    blocked[cy * dims[0] + cx] = true;
                }
            }
        }
        let max_speed = problem
            .robot
            .metric()
            .iter()
            .find_map(|t| match t {
                MetricTerm::Position { max_rate, .. } => Some(*max_rate),
                _ => None,
            })
            .unwrap_or(f64::INFINITY);
        let mut heuristic = RoadmapHeuristic {
            origin: env.min,
            cell,
            dims,
            distance: vec![f64::INFINITY; dims[0] * dims[1]],
            max_speed,
        };
        let goal = heuristic.cell_index(&problem.goal);
        let mut open = BinaryHeap::new();
        heuristic.distance[goal] = 0.0;
        open.push(Entry(0.0, goal));
        let diagonal = cell * std::f64::consts::SQRT_2;
        while let Some(Entry(d, i)) = open.pop() {
            if d > heuristic.distance[i] {
                continue;
            }
            let (cx, cy) = ((i % dims[0]) as i64, (i / dims[0]) as i64);
            for (dx, dy) in [
                (-1, 0),
                (1, 0),
                (0, -1),
                (0, 1),
                (-1, -1),
                (-1, 1),
                (1, -1),
                (1, 1),
            ] {
                let (nx, ny) = (cx + dx, cy + dy);
                if nx < 0 || ny < 0 || nx >= dims[0] as i64 || ny >= dims[1] as i64 {
                    continue;
                }
                let j = ny as usize * dims[0] + nx as usize;
                if blocked[j] {
                    continue;
                }
                let step = if dx != 0 && dy != 0 { diagonal } else { cell };
                if d + step < heuristic.distance[j] {
                    heuristic.distance[j] = d + step;
                    open.push(Entry(d + step, j));
                }
            }
        }
        heuristic
    }

    fn cell_index(&self, x: &[f64]) -> usize {
        let index = |k: usize| {
            let i = ((x[k] - self.origin[k]) / self.cell).floor();
            i.clamp(0.0, (self.dims[k] - 1) as f64) as usize
        };
        index(1) * self.dims[0] + index(0)
    }

    /// A lower bound (s) on the time for the position at `x` to reach the goal's position.
    pub fn time_to_goal(&self, x: &[f64]) -> f64 {
        let d = self.distance[self.cell_index(x)];
        let slack = 2.0 * self.cell * std::f64::consts::SQRT_2;
        ((d / OCTILE_EXCESS - slack).max(0.0)) / self.max_speed
    }
}
