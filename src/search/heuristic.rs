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

/// Shortest distances from cell `goal` over the free cells of `grid` (8-connected, diagonal
/// steps √2 cells long): each cell's distance (m), ∞ where unreachable or blocked.
///
/// Dijkstra with a bucket queue in place of a heap (Dial's algorithm): bucket k holds the cells
/// at distances in [k, k + 1) cells, and since no step is shorter than a cell, a bucket's cells
/// are final when it is reached, in any order; a step is shorter than two cells, so four buckets
/// used in turn hold everything queued. A cell that rounding brings back into the bucket being
/// worked is worked again, so the result is the one fixpoint of "each cell's distance is the
/// least over its neighbours of their distance plus the step", to the bit what a heap's Dijkstra
/// gives. It runs on a copy of the grid with a blocked border one cell wide, so that a neighbour
/// is an index offset with no bounds test.
fn grid_distances(grid: &MapGrid, blocked: &[bool], goal: usize) -> Vec<f64> {
    const BUCKETS: usize = 4;
    let [width, height] = grid.dims;
    let row = width + 2;
    // The padded cells of grid row cy.
    let padded_row = |cy: usize| (cy + 1) * row + 1..(cy + 1) * row + 1 + width;
    let mut free = vec![false; row * (height + 2)];
    for (cy, cells) in blocked.chunks(width).enumerate() {
        for (f, &b) in free[padded_row(cy)].iter_mut().zip(cells) {
            *f = !b;
        }
    }
    let (straight, diagonal) = (grid.cell, grid.cell * std::f64::consts::SQRT_2);
    let row = row as isize;
    let steps = [
        (-1, straight),
        (1, straight),
        (-row, straight),
        (row, straight),
        (-row - 1, diagonal),
        (-row + 1, diagonal),
        (row - 1, diagonal),
        (row + 1, diagonal),
    ];
    let mut distance = vec![f64::INFINITY; free.len()];
    // Whether a cell's neighbours were relaxed from its current distance.
    let mut settled = vec![false; free.len()];
    let mut buckets: [Vec<usize>; BUCKETS] = Default::default();
    let [gx, gy] = grid.cell_of_index(goal);
    let goal = padded_row(gy).start + gx;
    distance[goal] = 0.0;
    buckets[0].push(goal);
    let (mut current, mut queued) = (0, 1);
    while queued > 0 {
        while let Some(i) = buckets[current % BUCKETS].pop() {
            queued -= 1;
            if settled[i] {
                continue;
            }
            settled[i] = true;
            let d = distance[i];
            for &(offset, step) in &steps {
                let j = i.wrapping_add_signed(offset);
                if free[j] && d + step < distance[j] {
                    distance[j] = d + step;
                    settled[j] = false;
                    let bucket = ((d + step) / straight) as usize;
                    buckets[bucket.clamp(current, current + BUCKETS - 1) % BUCKETS].push(j);
                    queued += 1;
                }
            }
        }
        current += 1;
    }
    (0..height)
        .flat_map(|cy| distance[padded_row(cy)].iter().copied())
        .collect()
}

/// Cells along the map's longer side in the search's heuristic grid.
const CELLS_ALONG_LONGER_SIDE: f64 = 200.0;

impl RoadmapHeuristic {
    /// The search's heuristic for `problem`: its grid has `CELLS_ALONG_LONGER_SIDE` cells along
    /// the map's longer side. It depends on the problem alone, so a planner builds it once for
    /// all its searches (about 1 ms on the bugtrap maps, much of a short search).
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
        RoadmapHeuristic {
            grid,
            distance: grid_distances(&grid, &blocked, grid.clamped_cell_index(&problem.goal)),
            max_speed,
        }
    }

    /// A lower bound (s) on the time for the position at `x` to reach the goal's position.
    pub fn time_to_goal(&self, x: &[f64]) -> f64 {
        let d = self.distance[self.grid.clamped_cell_index(x)];
        let slack = 2.0 * self.grid.cell * std::f64::consts::SQRT_2;
        ((d / OCTILE_EXCESS - slack).max(0.0)) / self.max_speed
    }
}

#[cfg(test)]
mod tests {
    use rand::RngExt;

    use super::*;
    use crate::seed::rng_for;

    /// The distances by plain relaxation of every cell's 8 neighbours, repeated until nothing
    /// changes (Bellman–Ford on the grid).
    fn relaxed(grid: &MapGrid, blocked: &[bool], goal: usize) -> Vec<f64> {
        let [width, height] = grid.dims;
        let mut distance = vec![f64::INFINITY; blocked.len()];
        distance[goal] = 0.0;
        let mut changed = true;
        while changed {
            changed = false;
            for (cx, cy) in (0..height).flat_map(|cy| (0..width).map(move |cx| (cx, cy))) {
                let j = grid.index([cx, cy]);
                if blocked[j] {
                    continue;
                }
                for (dx, dy) in [-1isize, 0, 1]
                    .into_iter()
                    .flat_map(|dy| [-1isize, 0, 1].map(|dx| (dx, dy)))
                    .filter(|&step| step != (0, 0))
                {
                    let (Some(x), Some(y)) = (cx.checked_add_signed(dx), cy.checked_add_signed(dy))
                    else {
                        continue;
                    };
                    if x >= width || y >= height {
                        continue;
                    }
                    let step = if dx != 0 && dy != 0 {
                        grid.cell * std::f64::consts::SQRT_2
                    } else {
                        grid.cell
                    };
                    let through = distance[grid.index([x, y])] + step;
                    if through < distance[j] {
                        distance[j] = through;
                        changed = true;
                    }
                }
            }
        }
        distance
    }

    #[test]
    fn grid_distances_are_those_of_plain_relaxation_to_the_bit() {
        let mut rng = rng_for(7, 0);
        for (width, height, cell) in [(1, 1, 1.0), (1, 9, 0.3), (17, 1, 0.7), (31, 23, 0.37)] {
            let grid = MapGrid {
                origin: [-1.0, 2.0],
                cell,
                dims: [width, height],
            };
            for _ in 0..5 {
                let blocked: Vec<bool> = (0..grid.cell_count())
                    .map(|_| rng.random_bool(0.3))
                    .collect();
                let goal = rng.random_range(0..grid.cell_count());
                let distances = grid_distances(&grid, &blocked, goal);
                assert_eq!(distances, relaxed(&grid, &blocked, goal));
                assert_eq!(distances[goal], 0.0);
            }
        }
    }
}
