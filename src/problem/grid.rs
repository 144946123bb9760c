//! One grid of square cells over the map, for every place that rasterizes it: the collision
//! world's obstacle buckets and clearance field, the path test of random instances and the
//! roadmap heuristic of the search (dense, `MapGrid`), and the search's duplicate buckets
//! (sparse, `floor_cell`).
//!
//! Cell `[cx, cy]` spans `origin + [cx, cx + 1) · cell` by `origin + [cy, cy + 1) · cell`; dense
//! data lies row-major, y outer. The users differ in how an interval maps to cells (the cells it
//! touches or the cells it covers entirely, clamped into the grid or not), so each variant has
//! its own named function here rather than a flag, and each keeps the exact floating-point
//! operations of the code it replaced: the grids' answers must not change by a bit.

use std::ops::{Range, RangeInclusive};

/// The cell (unbounded, as a float) of a point `offset` m past a grid's origin along one axis:
/// ⌊offset / cell⌋, negative below the origin. The floor every grid here takes.
pub fn floor_cell(offset: f64, cell: f64) -> f64 {
    (offset / cell).floor()
}

/// Steps to the 4 edge neighbours of a cell: −x, +x, −y, +y.
const EDGE_STEPS: [[isize; 2]; 4] = [[-1, 0], [1, 0], [0, -1], [0, 1]];

/// A dense grid of `dims` square cells of side `cell` (m) whose lowest corner is `origin`.
#[derive(Debug, Clone, Copy)]
pub struct MapGrid {
    /// Lowest corner of cell `[0, 0]` (m).
    pub origin: [f64; 2],
    /// Side of a cell (m).
    pub cell: f64,
    /// Cells along x and y; at least 1 each.
    pub dims: [usize; 2],
}

impl MapGrid {
    /// The grid from `min` with as many cells of side `cell` as it takes to reach `max`, at least
    /// one per axis.
    pub fn covering(min: [f64; 2], max: [f64; 2], cell: f64) -> MapGrid {
        let dims = [
            ((max[0] - min[0]) / cell).ceil().max(1.0) as usize,
            ((max[1] - min[1]) / cell).ceil().max(1.0) as usize,
        ];
        MapGrid {
            origin: min,
            cell,
            dims,
        }
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.dims[0] * self.dims[1]
    }

    /// Row-major index of cell `[cx, cy]`.
    pub fn index(&self, [cx, cy]: [usize; 2]) -> usize {
        cy * self.dims[0] + cx
    }

    /// The cell `[cx, cy]` of a row-major index.
    pub fn cell_of_index(&self, index: usize) -> [usize; 2] {
        [index % self.dims[0], index / self.dims[0]]
    }

    /// The upper corner of the last cell (m): `origin + dims · cell`.
    pub fn upper_corner(&self) -> [f64; 2] {
        [
            self.origin[0] + self.dims[0] as f64 * self.cell,
            self.origin[1] + self.dims[1] as f64 * self.cell,
        ]
    }

    /// The centre of cell `i` along axis `k` (m).
    pub fn centre(&self, i: usize, k: usize) -> f64 {
        self.origin[k] + (i as f64 + 0.5) * self.cell
    }

    /// The fractional cell coordinate of `v` along axis `k`: `i` at the lower edge of cell `i`.
    pub fn coordinate(&self, v: f64, k: usize) -> f64 {
        (v - self.origin[k]) / self.cell
    }

    /// The cell along axis `k` holding `v`, clamped below to 0 only (NaN gives 0).
    pub fn floor_index(&self, v: f64, k: usize) -> usize {
        floor_cell(v - self.origin[k], self.cell).max(0.0) as usize
    }

    /// The cell along axis `k` holding `v`, clamped into the grid (NaN gives 0).
    pub fn clamped_index(&self, v: f64, k: usize) -> usize {
        self.floor_index(v, k).min(self.dims[k] - 1)
    }

    /// The row-major index of the cell holding position `p`, clamped into the grid.
    pub fn clamped_cell_index(&self, p: &[f64]) -> usize {
        self.index([self.clamped_index(p[0], 0), self.clamped_index(p[1], 1)])
    }

    /// The cell holding position `p`, None when `p` is outside the grid (a NaN coordinate is
    /// not outside: it counts as cell 0).
    pub fn cell_inside(&self, p: [f64; 2]) -> Option<[usize; 2]> {
        let fx = self.coordinate(p[0], 0);
        let fy = self.coordinate(p[1], 1);
        if fx < 0.0 || fy < 0.0 || fx >= self.dims[0] as f64 || fy >= self.dims[1] as f64 {
            return None;
        }
        Some([fx as usize, fy as usize])
    }

    /// The cells along axis `k` that the interval `[lo, hi]` touches, both ends clamped into the
    /// grid: never empty for `lo ≤ hi`; an interval beyond an edge gives the edge cell.
    pub fn touched_cells_clamped(&self, lo: f64, hi: f64, k: usize) -> RangeInclusive<usize> {
        self.clamped_index(lo, k)..=self.clamped_index(hi, k)
    }

    /// The cells along axis `k` that the interval `[lo, hi]` touches, with the first cell clamped
    /// below only: empty when the interval lies beyond the upper edge.
    pub fn touched_cells(&self, lo: f64, hi: f64, k: usize) -> RangeInclusive<usize> {
        self.floor_index(lo, k)..=self.clamped_index(hi, k)
    }

    /// Calls `f(cell index, distance)` for every cell in the ranges `xs` × `ys` (rows outer)
    /// with the distance (m) from its centre to the box `[lo, hi]` (0 inside): the clearance
    /// field and the path grid both paint the cells near each obstacle this way.
    pub fn box_distances(
        &self,
        xs: RangeInclusive<usize>,
        ys: RangeInclusive<usize>,
        lo: [f64; 2],
        hi: [f64; 2],
        mut f: impl FnMut(usize, f64),
    ) {
        for cy in ys {
            let y = self.centre(cy, 1);
            let gy = (lo[1] - y).max(y - hi[1]).max(0.0);
            for cx in xs.clone() {
                let x = self.centre(cx, 0);
                let gx = (lo[0] - x).max(x - hi[0]).max(0.0);
                f(self.index([cx, cy]), gx.hypot(gy));
            }
        }
    }

    /// The cells along axis `k` that the interval `[lo, hi]` covers entirely (a cell's edges
    /// count as inside), clamped into the grid; possibly empty.
    pub fn covered_cells(&self, lo: f64, hi: f64, k: usize) -> Range<usize> {
        let first = self.coordinate(lo, k).ceil().max(0.0) as usize;
        let end = self.floor_index(hi, k).min(self.dims[k]);
        first..end
    }

    /// The row-major indices of the up to 4 edge neighbours of the cell at `index` (−x, +x, −y,
    /// +y), within the grid.
    pub fn neighbours4(&self, index: usize) -> impl Iterator<Item = usize> + '_ {
        let [cx, cy] = self.cell_of_index(index);
        EDGE_STEPS.iter().filter_map(move |&[dx, dy]| {
            let x = cx.checked_add_signed(dx).filter(|&x| x < self.dims[0])?;
            let y = cy.checked_add_signed(dy).filter(|&y| y < self.dims[1])?;
            Some(self.index([x, y]))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 4 × 3 cells of 0.5 m from (−1, 2).
    fn grid() -> MapGrid {
        MapGrid {
            origin: [-1.0, 2.0],
            cell: 0.5,
            dims: [4, 3],
        }
    }

    #[test]
    fn floor_cell_rounds_down_on_both_sides_of_the_origin() {
        assert_eq!(floor_cell(0.0, 0.25), 0.0);
        assert_eq!(floor_cell(0.26, 0.25), 1.0);
        assert_eq!(floor_cell(-0.01, 0.25), -1.0);
        assert_eq!(floor_cell(-0.25, 0.25), -1.0);
        assert_eq!(floor_cell(-0.26, 0.25), -2.0);
    }

    #[test]
    fn covering_rounds_up_and_keeps_one_cell() {
        let g = MapGrid::covering([0.0, 1.0], [1.05, 1.5], 0.5);
        assert_eq!(g.dims, [3, 1]);
        assert_eq!(g.origin, [0.0, 1.0]);
        assert_eq!(g.cell_count(), 3);
        // Exact multiples add no cell; an empty extent still has one.
        assert_eq!(MapGrid::covering([0.0; 2], [2.0, 0.0], 0.5).dims, [4, 1]);
        assert_eq!(
            MapGrid::covering([0.0; 2], [-1.0, f64::NAN], 0.5).dims,
            [1, 1]
        );
    }

    #[test]
    fn indices_are_row_major_and_invert() {
        let g = grid();
        assert_eq!(g.cell_count(), 12);
        assert_eq!(g.index([0, 0]), 0);
        assert_eq!(g.index([3, 0]), 3);
        assert_eq!(g.index([0, 1]), 4);
        assert_eq!(g.index([2, 2]), 10);
        for i in 0..g.cell_count() {
            assert_eq!(g.index(g.cell_of_index(i)), i);
        }
        assert_eq!(g.upper_corner(), [1.0, 3.5]);
        assert_eq!(g.centre(0, 0), -0.75);
        assert_eq!(g.centre(2, 1), 3.25);
    }

    #[test]
    fn points_map_to_their_cells_clamped_or_not() {
        let g = grid();
        assert_eq!(g.coordinate(0.0, 0), 2.0);
        assert_eq!(g.floor_index(-0.76, 0), 0);
        assert_eq!(g.floor_index(0.2, 0), 2);
        assert_eq!(g.floor_index(-5.0, 0), 0, "below: clamped to 0");
        assert_eq!(g.floor_index(9.0, 0), 20, "above: not clamped");
        assert_eq!(g.clamped_index(9.0, 0), 3);
        assert_eq!(g.clamped_index(f64::NAN, 1), 0);
        assert_eq!(g.clamped_index(f64::INFINITY, 1), 2);
        assert_eq!(g.clamped_cell_index(&[0.2, 2.6]), 6);
        assert_eq!(g.clamped_cell_index(&[-9.0, 9.0, 1.0]), 8);
        assert_eq!(g.cell_inside([0.2, 2.6]), Some([2, 1]));
        assert_eq!(g.cell_inside([-1.0, 2.0]), Some([0, 0]));
        assert_eq!(g.cell_inside([1.0, 2.0]), None, "the upper edge is outside");
        assert_eq!(g.cell_inside([0.0, 1.99]), None);
        assert_eq!(g.cell_inside([0.0, f64::NAN]), Some([2, 0]));
    }

    #[test]
    fn interval_ranges_keep_their_own_edge_rules() {
        let g = grid();
        // Touched: every cell the closed interval meets.
        assert_eq!(g.touched_cells(-0.6, 0.0, 0), 0..=2);
        assert_eq!(g.touched_cells_clamped(-0.6, 0.0, 0), 0..=2);
        assert_eq!(g.touched_cells(-3.0, 9.0, 0), 0..=3);
        assert_eq!(g.touched_cells_clamped(-3.0, 9.0, 0), 0..=3);
        // Beyond the upper edge: empty unless clamped.
        assert!(g.touched_cells(5.0, 6.0, 0).is_empty());
        assert_eq!(g.touched_cells_clamped(5.0, 6.0, 0), 3..=3);
        // Covered: only whole cells, the edges inclusive.
        assert_eq!(g.covered_cells(-0.6, 0.0, 0), 1..2);
        assert_eq!(g.covered_cells(-0.5, 0.0, 0), 1..2);
        assert_eq!(g.covered_cells(-0.4, 0.4, 0), 2..2);
        assert_eq!(g.covered_cells(-3.0, 9.0, 0), 0..4);
        assert_eq!(g.covered_cells(2.0, 2.9, 1), 0..1);
    }

    #[test]
    fn neighbours_stay_in_the_grid_in_a_fixed_order() {
        let g = grid();
        let centre = g.index([1, 1]);
        assert_eq!(g.neighbours4(centre).collect::<Vec<_>>(), [4, 6, 1, 9]);
        assert_eq!(g.neighbours4(0).collect::<Vec<_>>(), [1, 4]);
        assert_eq!(g.neighbours4(11).collect::<Vec<_>>(), [10, 7]);
        let single = MapGrid::covering([0.0; 2], [1.0; 2], 1.0);
        assert_eq!(single.neighbours4(0).count(), 0);
    }
}
