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
use crate::problem::grid::MapGrid;
use crate::robot::MetricTerm;

/// Worst-case ratio of an 8-connected grid path to the straight line it approximates.
const OCTILE_EXCESS: f64 = 1.082_392_200_292_394; // 1 / cos(π/8)

/// Lower bounds on the time (s) from any position to the goal, per grid cell.
#[derive(Debug, Clone)]
pub struct RoadmapHeuristic {
    grid: MapGrid,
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

/// Cells along the map's longer side in the search's heuristic grid.
const CELLS_ALONG_LONGER_SIDE: f64 = 200.0;

impl RoadmapHeuristic {
    /// The search's heuristic for `problem`: its grid has `CELLS_ALONG_LONGER_SIDE` cells along
    /// the map's longer side. It depends on the problem alone, so a planner builds it once for
    /// all its searches (about 2 ms on the random instances, the whole of a short search).
    pub fn for_problem(problem: &Problem) -> RoadmapHeuristic {
        let env = problem.environment();
        let longer_side = (env.max[0] - env.min[0]).max(env.max[1] - env.min[1]);
        RoadmapHeuristic::new(problem, longer_side / CELLS_ALONG_LONGER_SIDE)
    }

    /// Builds the grid (cells of `cell` m) over the map and runs Dijkstra from the goal.
    pub fn new(problem: &Problem, cell: f64) -> RoadmapHeuristic {
        let env = &problem.environment();
        let grid = MapGrid::covering(env.min, env.max, cell);
        // A cell is blocked when one obstacle covers it entirely.
        let mut blocked = vec![false; grid.cell_count()];
        for o in &env.obstacles {
            let (h0, h1) = (0.5 * o.size[0], 0.5 * o.size[1]);
            let xs = grid.covered_cells(o.center[0] - h0, o.center[0] + h0, 0);
            let ys = grid.covered_cells(o.center[1] - h1, o.center[1] + h1, 1);
            for cy in ys {
                for cx in xs.clone() {
                    blocked[grid.index([cx, cy])] = true;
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
            grid,
            distance: vec![f64::INFINITY; grid.cell_count()],
            max_speed,
        };
        let goal = grid.clamped_cell_index(&problem.goal);
        let mut open = BinaryHeap::new();
        heuristic.distance[goal] = 0.0;
        open.push(Entry(0.0, goal));
        let diagonal = cell * std::f64::consts::SQRT_2;
        while let Some(Entry(d, i)) = open.pop() {
            if d > heuristic.distance[i] {
                continue;
            }
            for (j, is_diagonal) in grid.neighbours8(i) {
                if blocked[j] {
                    continue;
                }
                let step = if is_diagonal { diagonal } else { cell };
                if d + step < heuristic.distance[j] {
                    heuristic.distance[j] = d + step;
                    open.push(Entry(d + step, j));
                }
            }
        }
        heuristic
    }

    /// A lower bound (s) on the time for the position at `x` to reach the goal's position.
    pub fn time_to_goal(&self, x: &[f64]) -> f64 {
        let d = self.distance[self.grid.clamped_cell_index(x)];
        let slack = 2.0 * self.grid.cell * std::f64::consts::SQRT_2;
        ((d / OCTILE_EXCESS - slack).max(0.0)) / self.max_speed
    }
}
