//! The collision world: box obstacles in a uniform grid, queried with parry2d for a boolean
//! overlap test, and for the signed distance (with the closest-point normal) of a robot's
//! footprint in closed form (`box_distance`, checked against parry's GJK/EPA in its tests).
//!
//! The grid keeps the cost of a query proportional to the obstacles near the robot rather than to
//! all obstacles; parry types stay inside this file and `box_distance`'s tests.

use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::query;
use parry2d_f64::shape::Cuboid;

use super::Obstacle;
use super::box_distance::box_contact;
use super::grid::MapGrid;
use crate::robot::{BoxPart, MAX_NX, MAX_PARTS, Robot};

/// The signed distance between a robot footprint and the nearest obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignedDistance {
    /// Euclidean gap (m) when separated, minus the penetration depth when overlapping;
    /// +∞ when there are no obstacles.
    pub distance: f64,
    /// Unit normal pointing from the robot towards the obstacle (world frame).
    pub normal: [f64; 2],
    /// Witness point on the robot's footprint (world frame, m).
    pub point: [f64; 2],
    /// Index of the robot part (0 = body, 1 = trailer) that attains the distance.
    pub part: usize,
    /// The state component whose change rotates that part (its `BoxPart::angle_index`).
    pub angle_index: usize,
    /// Index of the obstacle that attains the distance, if any.
    pub obstacle: Option<usize>,
}

impl SignedDistance {
    /// No obstacle: infinitely far.
    pub const NONE: SignedDistance = SignedDistance {
        distance: f64::INFINITY,
        normal: [0.0; 2],
        point: [0.0; 2],
        part: 0,
        angle_index: 0,
        obstacle: None,
    };
}

#[derive(Debug, Clone)]
struct ObstacleShape {
    pose: Pose,
    cuboid: Cuboid,
    /// [min x, min y, max x, max y] (m).
    aabb: [f64; 4],
    /// The lowest grid cell (x, y) the obstacle occupies.
    first_cell: [usize; 2],
}

/// Obstacles indexed by a uniform grid (compressed rows: `cell_start[c]..cell_start[c+1]` in
/// `cell_items`), so that a query visits only the cells its robot's bounding box touches.
#[derive(Debug, Clone)]
pub struct CollisionWorld {
    obstacles: Vec<ObstacleShape>,
    grid: MapGrid,
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    clearance: ClearanceField,
}

/// Lower bounds on the distance from a point to the nearest obstacle, on a fine grid: a footprint
/// box whose circumscribed circle fits in the clearance is free without any exact test.
#[derive(Debug, Clone)]
struct ClearanceField {
    grid: MapGrid,
    /// Distance (m) from each cell centre to the nearest obstacle, capped at `CLEARANCE_CAP`.
    values: Vec<f32>,
}

/// Clearances beyond this (m) are not needed: footprints are smaller.
const CLEARANCE_CAP: f64 = 1.0;

impl ClearanceField {
    fn new(obstacles: &[ObstacleShape], lo: [f64; 2], hi: [f64; 2]) -> ClearanceField {
        let origin = [lo[0] - CLEARANCE_CAP, lo[1] - CLEARANCE_CAP];
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]) + 2.0 * CLEARANCE_CAP;
        let cell = (extent / 1024.0).max(0.05);
        let dims = [
            ((hi[0] - lo[0] + 2.0 * CLEARANCE_CAP) / cell).ceil() as usize + 1,
            ((hi[1] - lo[1] + 2.0 * CLEARANCE_CAP) / cell).ceil() as usize + 1,
        ];
        let grid = MapGrid { origin, cell, dims };
        let mut values = vec![CLEARANCE_CAP as f32; grid.cell_count()];
        for o in obstacles {
            let a = &o.aabb;
            let xs = grid.touched_cells_clamped(a[0] - CLEARANCE_CAP, a[2] + CLEARANCE_CAP, 0);
            let ys = grid.touched_cells_clamped(a[1] - CLEARANCE_CAP, a[3] + CLEARANCE_CAP, 1);
            grid.box_distances(xs, ys, [a[0], a[1]], [a[2], a[3]], |cell, distance| {
                values[cell] = values[cell].min(distance as f32);
            });
        }
        ClearanceField { grid, values }
    }

    /// A lower bound (m) on the distance from `p` to every obstacle.
    fn lower_bound(&self, p: [f64; 2]) -> f64 {
        let Some(cell) = self.grid.cell_inside(p) else {
            return CLEARANCE_CAP; // outside the field every obstacle is at least this far
        };
        let v = f64::from(self.values[self.grid.index(cell)]);
        // f32 rounding and the distance from the cell centre, both on the safe side.
        v * (1.0 - 1e-6) - std::f64::consts::FRAC_1_SQRT_2 * self.grid.cell - 1e-9
    }
}

/// Grid cells per side at most; cells are at least this many metres wide.
const MAX_CELLS_PER_SIDE: f64 = 128.0;
const MIN_CELL: f64 = 0.25;

fn part_shape(part: &BoxPart) -> (Pose, Cuboid) {
    let pose = Pose::new(Vector::new(part.center[0], part.center[1]), part.angle);
    let cuboid = Cuboid::new(Vector::new(part.half_extents[0], part.half_extents[1]));
    (pose, cuboid)
}

fn part_aabb(part: &BoxPart) -> [f64; 4] {
    let (s, c) = part.angle.sin_cos();
    let [hx, hy] = part.half_extents;
    let ex = (c * hx).abs() + (s * hy).abs();
    let ey = (s * hx).abs() + (c * hy).abs();
    [
        part.center[0] - ex,
        part.center[1] - ey,
        part.center[0] + ex,
        part.center[1] + ey,
    ]
}

impl CollisionWorld {
    /// Indexes the obstacles.
    pub fn new(obstacles: &[Obstacle]) -> CollisionWorld {
        let mut shapes: Vec<ObstacleShape> = obstacles
            .iter()
            .map(|o| {
                let half = [0.5 * o.size[0], 0.5 * o.size[1]];
                ObstacleShape {
                    pose: Pose::translation(o.center[0], o.center[1]),
                    cuboid: Cuboid::new(Vector::new(half[0], half[1])),
                    aabb: [
                        o.center[0] - half[0],
                        o.center[1] - half[1],
                        o.center[0] + half[0],
                        o.center[1] + half[1],
                    ],
                    first_cell: [0, 0],
                }
            })
            .collect();
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for s in &shapes {
            for k in 0..2 {
                lo[k] = lo[k].min(s.aabb[k]);
                hi[k] = hi[k].max(s.aabb[k + 2]);
            }
        }
        if shapes.is_empty() {
            lo = [0.0; 2];
            hi = [1.0; 2];
        }
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let cell = (extent / MAX_CELLS_PER_SIDE).max(MIN_CELL);
        let grid = MapGrid::covering(lo, hi, cell);
        let mut world = CollisionWorld {
            obstacles: Vec::new(),
            grid,
            cell_start: Vec::new(),
            cell_items: Vec::new(),
            clearance: ClearanceField::new(&shapes, lo, hi),
        };
        let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); grid.cell_count()];
        for (i, s) in shapes.iter_mut().enumerate() {
            let ([x0, y0], [x1, y1]) = world.cell_range(&s.aabb);
            s.first_cell = [x0, y0];
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    buckets[grid.index([cx, cy])].push(i as u32);
                }
            }
        }
        world.cell_start.push(0);
        for bucket in &buckets {
            world.cell_items.extend_from_slice(bucket);
            world.cell_start.push(world.cell_items.len() as u32);
        }
        world.obstacles = shapes;
        world
    }

    /// Number of obstacles.
    pub fn len(&self) -> usize {
        self.obstacles.len()
    }

    /// True when there are no obstacles.
    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty()
    }

    /// The lowest and highest cells an AABB touches, clamped to the grid (inclusive).
    fn cell_range(&self, aabb: &[f64; 4]) -> ([usize; 2], [usize; 2]) {
        let xs = self.grid.touched_cells_clamped(aabb[0], aabb[2], 0);
        let ys = self.grid.touched_cells_clamped(aabb[1], aabb[3], 1);
        ([*xs.start(), *ys.start()], [*xs.end(), *ys.end()])
    }

    /// Calls `visit` once with the index of every obstacle whose AABB overlaps `aabb`; stops early
    /// when `visit` returns false. An obstacle listed in several cells is visited only in the first
    /// cell that both it and the query cover.
    fn for_each_near(&self, aabb: &[f64; 4], mut visit: impl FnMut(usize) -> bool) {
        if self.obstacles.is_empty() {
            return;
        }
        let ([x0, y0], [x1, y1]) = self.cell_range(aabb);
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                let c = self.grid.index([cx, cy]);
                let items =
                    &self.cell_items[self.cell_start[c] as usize..self.cell_start[c + 1] as usize];
                for &i in items {
                    let shape = &self.obstacles[i as usize];
                    if cx != x0.max(shape.first_cell[0]) || cy != y0.max(shape.first_cell[1]) {
                        continue;
                    }
                    let o = &shape.aabb;
                    let overlaps =
                        o[0] <= aabb[2] && aabb[0] <= o[2] && o[1] <= aabb[3] && aabb[1] <= o[3];
                    if overlaps && !visit(i as usize) {
                        return;
                    }
                }
            }
        }
    }

    /// True when no part of the footprint overlaps an obstacle (touching counts as overlap).
    pub fn parts_free(&self, parts: &[BoxPart]) -> bool {
        parts.iter().all(|part| {
            // Circles around and inside the box settle most pairs without the exact test.
            let [hx, hy] = part.half_extents;
            // Squared radii against squared gaps: no `hypot` (a slow libm call) per obstacle.
            let (outer2, inner) = (hx * hx + hy * hy, hx.min(hy));
            let outer = outer2.sqrt();
            let [cx, cy] = part.center;
            if self.clearance.lower_bound(part.center) > outer {
                return true;
            }
            let window = [cx - outer, cy - outer, cx + outer, cy + outer];
            let mut shape = None;
            let mut free = true;
            self.for_each_near(&window, |i| {
                let o = &self.obstacles[i];
                let gap_x = (o.aabb[0] - cx).max(cx - o.aabb[2]).max(0.0);
                let gap_y = (o.aabb[1] - cy).max(cy - o.aabb[3]).max(0.0);
                let gap2 = gap_x * gap_x + gap_y * gap_y;
                free = if gap2 > outer2 {
                    true
                } else if gap2 < inner * inner {
                    false
                } else {
                    let (pose, cuboid) = *shape.get_or_insert_with(|| part_shape(part));
                    let relative = pose.inv_mul(&o.pose);
                    !query::details::intersection_test_cuboid_cuboid(&relative, &cuboid, &o.cuboid)
                };
                free
            });
            free
        })
    }

    /// True when the robot at state `x` overlaps no obstacle.
    pub fn is_free(&self, robot: &dyn Robot, x: &[f64]) -> bool {
        let mut parts = [BoxPart::default(); MAX_PARTS];
        let n = robot.num_parts();
        robot.collision_parts(x, &mut parts[..n]);
        self.parts_free(&parts[..n])
    }

    /// Signed distance of one footprint box to the nearest obstacle within `cutoff` (`NONE`
    /// when there is none; `f64::INFINITY` for the nearest at any range): searches a growing
    /// window around the box, which is exact because an obstacle at distance ≤ r has its AABB
    /// within r of the box's AABB.
    fn part_signed_distance(
        &self,
        part: &BoxPart,
        part_index: usize,
        cutoff: f64,
    ) -> SignedDistance {
        let mut best = SignedDistance::NONE;
        // The part lies within its circumscribed circle: a clearance beyond that circle plus
        // the cutoff leaves nothing to find.
        let [hx, hy] = part.half_extents;
        if self.obstacles.is_empty()
            || self.clearance.lower_bound(part.center) - (hx * hx + hy * hy).sqrt() > cutoff
        {
            return best;
        }
        let aabb = part_aabb(part);
        let sin_cos = part.angle.sin_cos();
        // The reach at which the window holds the whole grid, so that every obstacle is seen.
        let grid_hi = self.grid.upper_corner();
        let cover = [
            aabb[0] - self.grid.origin[0],
            aabb[1] - self.grid.origin[1],
            grid_hi[0] - aabb[2],
            grid_hi[1] - aabb[3],
        ]
        .into_iter()
        .fold(0.0, f64::max);
        // A finite cutoff is searched in one window; the exact search widens from one cell.
        let mut reach = if cutoff.is_finite() {
            cutoff
        } else {
            self.grid.cell
        };
        loop {
            let everything = reach >= cover;
            let last = everything || reach >= cutoff;
            let prediction = if everything { f64::MAX } else { reach };
            let window = [
                aabb[0] - reach,
                aabb[1] - reach,
                aabb[2] + reach,
                aabb[3] + reach,
            ];
            self.for_each_near(&window, |i| {
                let o = &self.obstacles[i].aabb;
                let obstacle_center = [0.5 * (o[0] + o[2]), 0.5 * (o[1] + o[3])];
                let obstacle_half = [0.5 * (o[2] - o[0]), 0.5 * (o[3] - o[1])];
                if let Some(c) = box_contact(
                    part.center,
                    sin_cos,
                    part.half_extents,
                    obstacle_center,
                    obstacle_half,
                    prediction,
                ) && c.distance < best.distance
                {
                    best = SignedDistance {
                        distance: c.distance,
                        normal: c.normal,
                        point: c.point,
                        part: part_index,
                        angle_index: part.angle_index,
                        obstacle: Some(i),
                    };
                }
                true
            });
            if best.distance <= reach || last {
                return best;
            }
            reach = (reach * 2.0).min(cutoff);
        }
    }

    /// Signed distance (m) between the robot at state `x` and the nearest obstacle, with the
    /// normal and witness point the trajectory optimizer linearizes around.
    pub fn signed_distance(&self, robot: &dyn Robot, x: &[f64]) -> SignedDistance {
        let mut each = [SignedDistance::NONE; MAX_PARTS];
        let n = self.part_signed_distances(robot, x, &mut each);
        each[..n]
            .iter()
            .copied()
            .fold(SignedDistance::NONE, |a, b| {
                if b.distance < a.distance { b } else { a }
            })
    }

    /// The signed distance of each footprint part (body, trailer) at state `x`, written into
    /// `out[..num_parts]`; returns the number of parts. The optimizer keeps every part clear.
    pub fn part_signed_distances(
        &self,
        robot: &dyn Robot,
        x: &[f64],
        out: &mut [SignedDistance],
    ) -> usize {
        self.part_signed_distances_within(robot, x, f64::INFINITY, out)
    }

    /// `part_signed_distances` for obstacles within `cutoff` (m) only: a part with none that
    /// near gets `SignedDistance::NONE`. Far cheaper in open space, where the exact search
    /// widens its window until it meets an obstacle; the optimizer ignores far obstacles anyway.
    pub fn part_signed_distances_within(
        &self,
        robot: &dyn Robot,
        x: &[f64],
        cutoff: f64,
        out: &mut [SignedDistance],
    ) -> usize {
        let mut parts = [BoxPart::default(); MAX_PARTS];
        let n = robot.num_parts();
        robot.collision_parts(x, &mut parts[..n]);
        for (i, part) in parts[..n].iter().enumerate() {
            out[i] = self.part_signed_distance(part, i, cutoff);
        }
        n
    }

    /// Gradient of the signed distance with respect to the state, written into `grad[..nx]`:
    /// the witness point moves with the robot's position and rotates about it with the angle of
    /// the part it lies on.
    pub fn signed_distance_gradient(
        &self,
        robot: &dyn Robot,
        x: &[f64],
        sd: &SignedDistance,
        grad: &mut [f64],
    ) {
        let nx = robot.nx();
        debug_assert!(nx <= MAX_NX);
        grad[..nx].fill(0.0);
        if sd.obstacle.is_none() {
            return;
        }
        let [nx_, ny_] = sd.normal;
        grad[0] = -nx_;
        grad[1] = -ny_;
        let arm = [sd.point[0] - x[0], sd.point[1] - x[1]];
        grad[sd.angle_index] = -(nx_ * -arm[1] + ny_ * arm[0]);
    }
}
