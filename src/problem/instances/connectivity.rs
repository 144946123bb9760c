//! The path test of random instances: is there a geometric path between a start and a goal? The
//! free space of the map for a disc of the robot's half-width, on a grid of `GRID_CELL` cells, is
//! cut into connected components once per map, so that every candidate pair is tested by
//! comparing two labels instead of by a search.
//!
//! The disc is the largest circle inside the robot's footprint: a map whose disc cannot get from
//! the start to the goal cannot be solved by the robot either, so such pairs are rejected; a path
//! for the disc does not promise one for the robot, whose body is longer than wide.

use std::collections::VecDeque;

use crate::problem::Environment;
use crate::problem::grid::MapGrid;
use crate::robot::{BoxPart, MAX_PARTS, Robot};

/// Cell side (m) of the grid on which the path test runs its BFS.
pub(super) const GRID_CELL: f64 = 0.1;

/// The robot's half-width (m): the smallest half side of its footprint boxes, at the zero state.
pub(super) fn half_width(robot: &dyn Robot) -> f64 {
    let mut parts = [BoxPart::default(); MAX_PARTS];
    let n = robot.num_parts();
    robot.collision_parts(&vec![0.0; robot.nx()], &mut parts[..n]);
    parts[..n]
        .iter()
        .map(|p| p.half_extents[0].min(p.half_extents[1]))
        .fold(f64::INFINITY, f64::min)
}

/// The free space of a map for a disc of the robot's half-width, on a grid of `GRID_CELL` cells
/// from the origin to the map's upper corner, labelled into connected components (4-neighbour
/// BFS): two positions are joined by a geometric path when their cells are free and carry the
/// same label.
pub(super) struct PathGrid {
    grid: MapGrid,
    /// Component of each cell (row-major, y outer); `BLOCKED` where the disc hits an obstacle or
    /// leaves the map.
    labels: Vec<u32>,
}

const BLOCKED: u32 = u32::MAX;

impl PathGrid {
    /// Rasterizes the free space of the map `[0, environment.max]` for a disc of `radius` (m) at
    /// each cell centre and labels its components.
    pub(super) fn new(environment: &Environment, radius: f64) -> PathGrid {
        let [w, h] = environment.max;
        let grid = MapGrid::covering([0.0; 2], environment.max, GRID_CELL);
        let mut free: Vec<bool> = (0..grid.cell_count())
            .map(|c| {
                let [cx, cy] = grid.cell_of_index(c);
                let (x, y) = (grid.centre(cx, 0), grid.centre(cy, 1));
                x >= radius && y >= radius && x <= w - radius && y <= h - radius
            })
            .collect();
        for o in &environment.obstacles {
            let lo = [o.center[0] - 0.5 * o.size[0], o.center[1] - 0.5 * o.size[1]];
            let hi = [o.center[0] + 0.5 * o.size[0], o.center[1] + 0.5 * o.size[1]];
            let xs = grid.touched_cells(lo[0] - radius, hi[0] + radius, 0);
            let ys = grid.touched_cells(lo[1] - radius, hi[1] + radius, 1);
            grid.box_distances(xs, ys, lo, hi, |cell, distance| {
                if distance <= radius {
                    free[cell] = false;
                }
            });
        }
        let mut labels = vec![BLOCKED; free.len()];
        let mut queue = VecDeque::new();
        let mut next = 0;
        for seed in 0..free.len() {
            if !free[seed] || labels[seed] != BLOCKED {
                continue;
            }
            labels[seed] = next;
            queue.push_back(seed);
            while let Some(c) = queue.pop_front() {
                for n in grid.neighbours4(c) {
                    if free[n] && labels[n] == BLOCKED {
                        labels[n] = next;
                        queue.push_back(n);
                    }
                }
            }
            next += 1;
        }
        PathGrid { grid, labels }
    }

    /// The component of the cell holding position `p` (clamped into the grid), None when that
    /// cell is blocked.
    pub(super) fn component(&self, p: [f64; 2]) -> Option<u32> {
        let label = self.labels[self.grid.clamped_cell_index(&p)];
        (label != BLOCKED).then_some(label)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_maps::map;
    use super::*;
    use crate::robot::robot_by_name;

    const LEFT: [f64; 2] = [1.0, 1.5];
    const RIGHT: [f64; 2] = [5.0, 1.5];

    #[test]
    fn an_open_map_is_one_component_inside_its_border() {
        let grid = PathGrid::new(&map(&[]), 0.2);
        let left = grid.component(LEFT).expect("free");
        assert_eq!(grid.component(RIGHT), Some(left));
        assert_eq!(grid.component([3.0, 2.75]), Some(left));
        // Within the radius of the map's edge the disc leaves the map.
        assert_eq!(grid.component([0.05, 1.5]), None);
        assert_eq!(grid.component([5.95, 2.95]), None);
        // Points outside the map take the nearest edge cell.
        assert_eq!(grid.component([-3.0, 1.5]), None);
    }

    #[test]
    fn a_wall_splits_the_map_and_a_gap_joins_it() {
        let wall = PathGrid::new(&map(&[[2.9, 0.0, 3.1, 3.0]]), 0.2);
        let (left, right) = (wall.component(LEFT), wall.component(RIGHT));
        assert!(left.is_some() && right.is_some());
        assert_ne!(left, right, "a full-height wall");
        // Blocked within the radius of the wall, free beyond it.
        assert_eq!(wall.component([3.0, 1.5]), None);
        assert_eq!(wall.component([2.75, 1.5]), None);
        assert_eq!(wall.component([2.55, 1.5]), left);

        // A 1 m gap at the top lets the 0.4 m disc through.
        let gap = PathGrid::new(&map(&[[2.9, 0.0, 3.1, 2.0]]), 0.2);
        assert!(gap.component(LEFT).is_some());
        assert_eq!(gap.component(LEFT), gap.component(RIGHT));

        // A 0.3 m gap between two wall pieces does not.
        let narrow = PathGrid::new(&map(&[[2.9, 0.0, 3.1, 1.3], [2.9, 1.6, 3.1, 3.0]]), 0.2);
        assert_ne!(narrow.component(LEFT), narrow.component(RIGHT));
        // The same gap is wide enough for a smaller disc.
        let small = PathGrid::new(&map(&[[2.9, 0.0, 3.1, 1.3], [2.9, 1.6, 3.1, 3.0]]), 0.1);
        assert_eq!(small.component(LEFT), small.component(RIGHT));
    }

    #[test]
    fn an_enclosed_pocket_is_its_own_component() {
        // A 2 m × 1.6 m room with 0.2 m walls around (1, 0.7)–(3, 2.3).
        let room = [
            [0.8, 0.5, 3.2, 0.7],
            [0.8, 2.3, 3.2, 2.5],
            [0.8, 0.5, 1.0, 2.5],
            [3.0, 0.5, 3.2, 2.5],
        ];
        let grid = PathGrid::new(&map(&room), 0.2);
        let inside = grid.component([2.0, 1.5]).expect("room for the disc");
        let outside = grid.component(RIGHT).expect("free");
        assert_ne!(inside, outside);
        assert_eq!(grid.component([0.4, 2.8]), Some(outside));
    }

    #[test]
    fn the_half_width_is_the_smallest_half_side_of_the_footprint() {
        // Every robot here is 0.25 m wide; the car's trailer is shorter, but as wide.
        for name in ["unicycle1_v0", "unicycle2_v0", "car1_v0"] {
            let robot = robot_by_name(name).unwrap();
            assert_eq!(half_width(robot.as_ref()), 0.125, "{name}");
        }
    }
}
