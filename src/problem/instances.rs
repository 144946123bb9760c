//! Random problem instances (paper §V.A): a W×H map, axis-aligned boxes added at random positions
//! until the obstacle density (the exact area of their union over the map area) reaches a target,
//! and a start and a goal that are collision-free, far apart and joined by a geometric path.
//!
//! Every random choice comes from `rng_for(seed, index)`, so an instance depends only on its
//! parameters, the seed and its index, not on which thread made it or in which order. Lengths are
//! rounded to millimetres and angles to milliradians, and every check runs on the rounded values,
//! so that the file holds exactly the instance that was checked.

use std::collections::VecDeque;
use std::path::Path;
use std::sync::Arc;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{CollisionWorld, Environment, Obstacle, Problem};
use crate::error::{InputError, read_text, write_atomic};
use crate::robot::{BoxPart, MAX_PARTS, Robot};
use crate::seed::rng_for;

/// Area (m²) of the union of `boxes`, each clipped to the rectangle `[clip_min, clip_max]`.
///
/// Exact: the x coordinates of the box edges cut the plane into slabs (coordinate compression),
/// and in each slab the covered length in y is the merged union of the spanning boxes' intervals.
/// Overlaps count once, unlike the paper's reference code. Boxes outside the rectangle, empty
/// boxes and boxes with non-finite numbers contribute nothing. O(n² log n) for n boxes.
pub fn union_area(boxes: &[Obstacle], clip_min: [f64; 2], clip_max: [f64; 2]) -> f64 {
    let rects: Vec<[f64; 4]> = boxes
        .iter()
        .filter_map(|o| {
            let x0 = (o.center[0] - 0.5 * o.size[0]).max(clip_min[0]);
            let y0 = (o.center[1] - 0.5 * o.size[1]).max(clip_min[1]);
            let x1 = (o.center[0] + 0.5 * o.size[0]).min(clip_max[0]);
            let y1 = (o.center[1] + 0.5 * o.size[1]).min(clip_max[1]);
            (x0 < x1 && y0 < y1).then_some([x0, y0, x1, y1])
        })
        .collect();
    let mut xs: Vec<f64> = rects.iter().flat_map(|r| [r[0], r[2]]).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let mut spans: Vec<(f64, f64)> = Vec::with_capacity(rects.len());
    let mut area = 0.0;
    for slab in xs.windows(2) {
        let (a, b) = (slab[0], slab[1]);
        spans.clear();
        spans.extend(
            rects
                .iter()
                .filter(|r| r[0] <= a && r[2] >= b)
                .map(|r| (r[1], r[3])),
        );
        spans.sort_by(|p, q| p.0.total_cmp(&q.0));
        let mut covered = 0.0;
        let mut reach = f64::NEG_INFINITY;
        for &(lo, hi) in &spans {
            if hi > reach {
                covered += hi - lo.max(reach);
                reach = hi;
            }
        }
        area += covered * (b - a);
    }
    area
}

/// How random instances are drawn. Ranges are `[min, max]`, sampled uniformly per instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InstanceParams {
    /// Map width W (m); default [5, 10] as in the paper. At most 100 m (the path test's grid).
    pub width_range: [f64; 2],
    /// Map height H (m); default [5, 10].
    pub height_range: [f64; 2],
    /// Target obstacle density, union area / map area; default [0.1, 0.4], below 0.9.
    pub density_range: [f64; 2],
    /// Side length (m) of a box, drawn per side; default [0.3, 1.5]: from a little above the
    /// robots' width (0.25 m) to about three robot lengths, so that maps have both clutter and
    /// walls. At least 0.05 m. Boxes are clipped to the map, and the last box may be shrunk to
    /// land on the density target, so a stored box can be smaller than the minimum.
    pub obstacle_size_range: [f64; 2],
    /// Smallest start–goal distance (m); None: half the smaller side of each map.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_separation: Option<f64>,
    /// Smallest signed distance (m) between the robot at the start or goal and any obstacle;
    /// default 0.1.
    pub clearance: f64,
}

impl Default for InstanceParams {
    fn default() -> Self {
        InstanceParams {
            width_range: [5.0, 10.0],
            height_range: [5.0, 10.0],
            density_range: [0.1, 0.4],
            obstacle_size_range: [0.3, 1.5],
            min_separation: None,
            clearance: 0.1,
        }
    }
}

/// Largest map side (m): the path test's grid has `MAX_SIDE / GRID_CELL` cells per side at most.
const MAX_SIDE: f64 = 100.0;
/// Smallest map side (m): room for a robot at two separated places.
const MIN_SIDE: f64 = 1.0;
/// Smallest obstacle side (m) that may be asked for.
const MIN_OBSTACLE_SIDE: f64 = 0.05;
/// Density targets must stay below this: denser maps leave no room for a path.
const MAX_DENSITY: f64 = 0.9;

impl InstanceParams {
    /// Checks the ranges (ordered, finite, in their allowed intervals); errors name `file` and
    /// the field.
    pub fn validate(&self, file: &str) -> Result<(), InputError> {
        self.check(file, "")
    }

    /// `validate` with `prefix` before every field name (for params nested in a file, e.g.
    /// `instances.` in a dataset config).
    pub fn check(&self, file: &str, prefix: &str) -> Result<(), InputError> {
        let bad = |field: &str, message: String| {
            Err(InputError::field(file, format!("{prefix}{field}"), message))
        };
        // (field, range, smallest min, largest max, whether the max itself is allowed)
        let ranges = [
            ("width_range", self.width_range, MIN_SIDE, MAX_SIDE, true),
            ("height_range", self.height_range, MIN_SIDE, MAX_SIDE, true),
            ("density_range", self.density_range, 0.0, MAX_DENSITY, false),
            (
                "obstacle_size_range",
                self.obstacle_size_range,
                MIN_OBSTACLE_SIDE,
                f64::MAX,
                true,
            ),
        ];
        for (field, [lo, hi], min, max, max_allowed) in ranges {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return bad(
                    field,
                    format!(
                        "must be two finite numbers [min, max] with min ≤ max, got [{lo}, {hi}]"
                    ),
                );
            }
            if lo < min {
                return bad(field, format!("min must be at least {min}, got {lo}"));
            }
            if hi > max || (hi == max && !max_allowed) {
                let relation = if max_allowed { "at most" } else { "below" };
                return bad(field, format!("max must be {relation} {max}, got {hi}"));
            }
        }
        if let Some(m) = self.min_separation {
            let diagonal = self.width_range[0].hypot(self.height_range[0]);
            if !(m.is_finite() && m >= 0.0) {
                return bad(
                    "min_separation",
                    format!("must be a distance ≥ 0 m, got {m}"),
                );
            }
            if m >= diagonal {
                return bad(
                    "min_separation",
                    format!("{m} m does not fit in the smallest map (diagonal {diagonal:.3} m)"),
                );
            }
        }
        if !(self.clearance.is_finite() && self.clearance >= 0.0) {
            return bad(
                "clearance",
                format!("must be a distance ≥ 0 m, got {}", self.clearance),
            );
        }
        Ok(())
    }
}

/// How an instance was made: the `generation:` map of its file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerationInfo {
    /// The `--seed` of the run.
    pub seed: u64,
    /// The instance's index: its RNG stream under `seed`.
    pub index: u64,
    /// Map width W (m); the map spans (0, 0) to (W, H).
    pub width: f64,
    /// Map height H (m).
    pub height: f64,
    /// The density that was aimed at.
    pub target_density: f64,
    /// The achieved density: exact union area of the obstacles over W·H.
    pub density: f64,
    /// Number of boxes.
    pub obstacle_count: usize,
    /// Distance (m) between the start and goal positions.
    pub separation: f64,
    /// The parameters the instance was drawn with.
    pub params: InstanceParams,
}

/// A random problem with how it was generated.
#[derive(Debug, Clone)]
pub struct Instance {
    /// The problem, as `Problem::load` reads it back from the file.
    pub problem: Problem,
    /// The generation parameters and achieved features.
    pub generation: GenerationInfo,
}

/// Why no instance could be generated.
#[derive(Debug, thiserror::Error)]
pub enum InstanceError {
    /// The parameters are invalid.
    #[error(transparent)]
    Params(#[from] InputError),
    /// Every map drawn was rejected (see `reason` for the last rejection).
    #[error(
        "seed {seed}, index {index}: no valid instance in {maps} maps; the last one failed because {reason}"
    )]
    Exhausted {
        /// The seed.
        seed: u64,
        /// The instance index.
        index: u64,
        /// How many maps were drawn.
        maps: usize,
        /// Why the last map was rejected.
        reason: String,
    },
}

/// Maps drawn per instance before giving up.
const MAX_MAPS: usize = 20;
/// Starts tried per map before drawing a new map.
const MAX_PAIRS: usize = 20;
/// Random states drawn per start, and per goal for one start.
const MAX_STATE_DRAWS: usize = 100;
/// Most boxes per map: keeps the union computation cheap.
const MAX_OBSTACLES: usize = 4096;
/// A box that overshoots the target density by more than this is shrunk.
const DENSITY_OVERSHOOT: f64 = 0.01;
/// Cell side (m) of the grid on which the path test runs its BFS.
const GRID_CELL: f64 = 0.1;

/// Rounds a length (m) to millimetres or an angle (rad) to milliradians.
fn round_milli(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

/// Generates instance `index` under `seed` for `robot`: the map, obstacles, start and goal.
///
/// A map whose obstacles leave no start–goal pair (free with `params.clearance`, inside the map,
/// `min_separation` apart and connected on the path-test grid) is rejected and the next map is
/// drawn from the same RNG; after `MAX_MAPS` maps the error says why the last one failed.
pub fn generate_instance(
    robot: Arc<dyn Robot>,
    params: &InstanceParams,
    seed: u64,
    index: u64,
) -> Result<Instance, InstanceError> {
    params.validate("instance parameters")?;
    let mut rng = rng_for(seed, index);
    let half_width = half_width(robot.as_ref());
    let mut reason = String::new();
    for _ in 0..MAX_MAPS {
        let width = round_milli(rng.random_range(params.width_range[0]..=params.width_range[1]));
        let height = round_milli(rng.random_range(params.height_range[0]..=params.height_range[1]));
        let drawn = rng.random_range(params.density_range[0]..=params.density_range[1]);
        let target = (drawn * 1e4).round() / 1e4;
        let obstacles = match place_obstacles(
            &mut rng,
            [width, height],
            target,
            params.obstacle_size_range,
        ) {
            Ok(obstacles) => obstacles,
            Err(why) => {
                reason = why;
                continue;
            }
        };
        let environment = Environment {
            min: [0.0, 0.0],
            max: [width, height],
            obstacles,
        };
        let world = CollisionWorld::new(&environment.obstacles);
        let grid = PathGrid::new(&environment, half_width);
        let min_separation = params.min_separation.unwrap_or(0.5 * width.min(height));
        let placer = StatePlacer {
            robot: robot.as_ref(),
            environment: &environment,
            world: &world,
            grid: &grid,
            clearance: params.clearance,
        };
        match placer.start_and_goal(&mut rng, min_separation) {
            Ok((start, goal)) => {
                let density = union_area(&environment.obstacles, [0.0; 2], [width, height])
                    / (width * height);
                let separation = (start[0] - goal[0]).hypot(start[1] - goal[1]);
                let generation = GenerationInfo {
                    seed,
                    index,
                    width,
                    height,
                    target_density: target,
                    density,
                    obstacle_count: environment.obstacles.len(),
                    separation,
                    params: params.clone(),
                };
                let problem = Problem {
                    name: Some(format!("random_{}_{seed}_{index:04}", robot.name())),
                    environment,
                    robot,
                    start,
                    goal,
                };
                return Ok(Instance {
                    problem,
                    generation,
                });
            }
            Err(why) => reason = why,
        }
    }
    Err(InstanceError::Exhausted {
        seed,
        index,
        maps: MAX_MAPS,
        reason,
    })
}

/// The robot's half-width (m): the smallest half side of its footprint boxes, at the zero state.
fn half_width(robot: &dyn Robot) -> f64 {
    let mut parts = [BoxPart::default(); MAX_PARTS];
    let n = robot.num_parts();
    robot.collision_parts(&vec![0.0; robot.nx()], &mut parts[..n]);
    parts[..n]
        .iter()
        .map(|p| p.half_extents[0].min(p.half_extents[1]))
        .fold(f64::INFINITY, f64::min)
}

/// The box with corners `lo`, `hi` clipped to the map `[0, size]` and rounded to millimetres;
/// None when less than a millimetre of it is inside.
fn clipped_box(lo: [f64; 2], hi: [f64; 2], size: [f64; 2]) -> Option<Obstacle> {
    let mut center = [0.0; 2];
    let mut sides = [0.0; 2];
    for k in 0..2 {
        let a = round_milli(lo[k].max(0.0));
        let b = round_milli(hi[k].min(size[k]));
        if b - a < 1e-3 - 1e-9 {
            return None;
        }
        // The centre of two millimetre values is exact at a tenth of a millimetre.
        center[k] = ((a + b) * 1e4 * 0.5).round() / 1e4;
        sides[k] = round_milli(b - a);
    }
    Some(Obstacle {
        center,
        size: sides,
    })
}

/// Boxes at uniform random centres, added until their union covers `target` of the map; a box
/// that would overshoot by more than `DENSITY_OVERSHOOT` is shrunk about its centre (bisection on
/// its scale) so that the density lands in [target, target + DENSITY_OVERSHOOT].
fn place_obstacles(
    rng: &mut ChaCha8Rng,
    size: [f64; 2],
    target: f64,
    side_range: [f64; 2],
) -> Result<Vec<Obstacle>, String> {
    let map_area = size[0] * size[1];
    let goal = target * map_area;
    let ceiling = (target + DENSITY_OVERSHOOT) * map_area;
    let mut obstacles: Vec<Obstacle> = Vec::new();
    let mut covered = 0.0;
    // Area a box adds to the union of the boxes so far.
    let added = |obstacles: &[Obstacle], o: &Obstacle| {
        let lo = [o.center[0] - 0.5 * o.size[0], o.center[1] - 0.5 * o.size[1]];
        let hi = [o.center[0] + 0.5 * o.size[0], o.center[1] + 0.5 * o.size[1]];
        o.size[0] * o.size[1] - union_area(obstacles, lo, hi)
    };
    let mut draws = 0;
    while covered < goal {
        draws += 1;
        if obstacles.len() >= MAX_OBSTACLES || draws > 20 * MAX_OBSTACLES {
            return Err(format!(
                "density {target} needs more than {MAX_OBSTACLES} boxes of these sizes"
            ));
        }
        let sides = [
            rng.random_range(side_range[0]..=side_range[1]),
            rng.random_range(side_range[0]..=side_range[1]),
        ];
        let center = [
            rng.random_range(0.0..=size[0]),
            rng.random_range(0.0..=size[1]),
        ];
        let scaled = |s: f64| {
            let half = [0.5 * s * sides[0], 0.5 * s * sides[1]];
            clipped_box(
                [center[0] - half[0], center[1] - half[1]],
                [center[0] + half[0], center[1] + half[1]],
                size,
            )
        };
        let Some(mut candidate) = scaled(1.0) else {
            continue;
        };
        let mut gain = added(&obstacles, &candidate);
        if covered + gain > ceiling {
            // The union grows monotonically with the scale: bisect into the band.
            let (mut lo, mut hi) = (0.0, 1.0);
            let mut landed = None;
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                let Some(box_mid) = scaled(mid) else {
                    lo = mid;
                    continue;
                };
                let g = added(&obstacles, &box_mid);
                if covered + g > ceiling {
                    hi = mid;
                } else if covered + g < goal {
                    lo = mid;
                } else {
                    landed = Some((box_mid, g));
                    break;
                }
            }
            match landed {
                Some((b, g)) => (candidate, gain) = (b, g),
                None => continue,
            }
        }
        if gain > 0.0 {
            obstacles.push(candidate);
            covered += gain;
        }
    }
    Ok(obstacles)
}

/// The free space of a map for a disc of the robot's half-width, on a grid of `GRID_CELL` cells,
/// labelled into connected components (4-neighbour BFS): two positions are joined by a geometric
/// path when their cells are free and carry the same label.
struct PathGrid {
    dims: [usize; 2],
    /// Component of each cell (row-major, y outer); `BLOCKED` where the disc hits an obstacle or
    /// leaves the map.
    labels: Vec<u32>,
}

const BLOCKED: u32 = u32::MAX;

impl PathGrid {
    fn new(environment: &Environment, radius: f64) -> PathGrid {
        let [w, h] = environment.max;
        let dims = [
            ((w / GRID_CELL).ceil() as usize).max(1),
            ((h / GRID_CELL).ceil() as usize).max(1),
        ];
        let centre = |i: usize| (i as f64 + 0.5) * GRID_CELL;
        let mut free: Vec<bool> = (0..dims[0] * dims[1])
            .map(|c| {
                let (x, y) = (centre(c % dims[0]), centre(c / dims[0]));
                x >= radius && y >= radius && x <= w - radius && y <= h - radius
            })
            .collect();
        for o in &environment.obstacles {
            let lo = [o.center[0] - 0.5 * o.size[0], o.center[1] - 0.5 * o.size[1]];
            let hi = [o.center[0] + 0.5 * o.size[0], o.center[1] + 0.5 * o.size[1]];
            let cells = |k: usize| {
                let first = ((lo[k] - radius) / GRID_CELL).floor().max(0.0) as usize;
                let last =
                    (((hi[k] + radius) / GRID_CELL).floor().max(0.0) as usize).min(dims[k] - 1);
                first..=last
            };
            for cy in cells(1) {
                let gy = (lo[1] - centre(cy)).max(centre(cy) - hi[1]).max(0.0);
                for cx in cells(0) {
                    let gx = (lo[0] - centre(cx)).max(centre(cx) - hi[0]).max(0.0);
                    if gx.hypot(gy) <= radius {
                        free[cy * dims[0] + cx] = false;
                    }
                }
            }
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
                let (cx, cy) = (c % dims[0], c / dims[0]);
                let neighbours = [
                    (cx > 0).then(|| c - 1),
                    (cx + 1 < dims[0]).then_some(c + 1),
                    (cy > 0).then(|| c - dims[0]),
                    (cy + 1 < dims[1]).then_some(c + dims[0]),
                ];
                for n in neighbours.into_iter().flatten() {
                    if free[n] && labels[n] == BLOCKED {
                        labels[n] = next;
                        queue.push_back(n);
                    }
                }
            }
            next += 1;
        }
        PathGrid { dims, labels }
    }

    /// The component of the cell holding position `p`, None when that cell is blocked.
    fn component(&self, p: [f64; 2]) -> Option<u32> {
        let index =
            |v: f64, k: usize| ((v / GRID_CELL).floor().max(0.0) as usize).min(self.dims[k] - 1);
        let label = self.labels[index(p[1], 1) * self.dims[0] + index(p[0], 0)];
        (label != BLOCKED).then_some(label)
    }
}

/// Draws start and goal states on one map.
struct StatePlacer<'a> {
    robot: &'a dyn Robot,
    environment: &'a Environment,
    world: &'a CollisionWorld,
    grid: &'a PathGrid,
    clearance: f64,
}

impl StatePlacer<'_> {
    /// A start and a goal at least `min_separation` apart in the same free component.
    fn start_and_goal(
        &self,
        rng: &mut ChaCha8Rng,
        min_separation: f64,
    ) -> Result<(Vec<f64>, Vec<f64>), String> {
        let mut reason = "no collision-free start was found".to_string();
        for _ in 0..MAX_PAIRS {
            let Some((start, component)) = (0..MAX_STATE_DRAWS).find_map(|_| self.free_state(rng))
            else {
                continue;
            };
            reason = format!(
                "no goal at least {min_separation:.3} m from a start was reachable from it"
            );
            for _ in 0..MAX_STATE_DRAWS {
                let Some((goal, goal_component)) = self.free_state(rng) else {
                    continue;
                };
                let separation = (start[0] - goal[0]).hypot(start[1] - goal[1]);
                if separation >= min_separation && goal_component == component {
                    return Ok((start, goal));
                }
            }
        }
        Err(reason)
    }

    /// One random state, with the component of its position when it is valid as a start or goal:
    /// the position uniform in the map, a uniform heading, every other angle (the trailer) equal
    /// to the heading, every other component (velocities) 0 clamped into its bounds; valid when
    /// the whole footprint is inside the map, `clearance` from the obstacles and its grid cell free.
    fn free_state(&self, rng: &mut ChaCha8Rng) -> Option<(Vec<f64>, u32)> {
        let robot = self.robot;
        let [w, h] = self.environment.max;
        let angles = robot.angle_indices();
        let (lb, ub) = robot.state_bounds();
        let mut x = vec![0.0; robot.nx()];
        x[0] = round_milli(rng.random_range(0.0..=w));
        x[1] = round_milli(rng.random_range(0.0..=h));
        // Milliradians in [−π, π).
        let heading = f64::from(rng.random_range(-3141..=3141)) / 1e3;
        for (i, xi) in x.iter_mut().enumerate().skip(2) {
            *xi = if angles.contains(&i) {
                heading
            } else {
                0.0_f64.clamp(lb[i], ub[i])
            };
        }
        if robot.state_violation(&x) > 0.0 || !self.footprint_inside(&x) {
            return None;
        }
        let component = self.grid.component([x[0], x[1]])?;
        (self.world.signed_distance(robot, &x).distance >= self.clearance).then_some((x, component))
    }

    /// True when every footprint box at `x` lies inside the map.
    fn footprint_inside(&self, x: &[f64]) -> bool {
        let mut parts = [BoxPart::default(); MAX_PARTS];
        let n = self.robot.num_parts();
        self.robot.collision_parts(x, &mut parts[..n]);
        let (min, max) = (self.environment.min, self.environment.max);
        parts[..n].iter().all(|p| {
            let (s, c) = p.angle.sin_cos();
            let [hx, hy] = p.half_extents;
            let extent = [
                (c * hx).abs() + (s * hy).abs(),
                (s * hx).abs() + (c * hy).abs(),
            ];
            (0..2).all(|k| p.center[k] - extent[k] >= min[k] && p.center[k] + extent[k] <= max[k])
        })
    }
}

#[derive(Serialize)]
struct GenerationSection<'a> {
    generation: &'a GenerationInfo,
}

impl Instance {
    /// The instance file: dynobench problem YAML (vectors in flow style) followed by the
    /// top-level `generation:` map, which `Problem::load` ignores.
    pub fn to_yaml(&self) -> String {
        let mut out = self.problem.to_yaml();
        let section = GenerationSection {
            generation: &self.generation,
        };
        out.push_str(
            &serde_yaml_ng::to_string(&section).expect("plain numbers and ranges always serialize"),
        );
        out
    }

    /// Writes the instance file atomically.
    pub fn save(&self, path: &Path) -> Result<(), InputError> {
        write_atomic(path, self.to_yaml().as_bytes())
    }

    /// Reads an instance file: the problem (validated as by `Problem::load`) and its
    /// `generation:` map, which must be present and well-formed.
    pub fn load(path: &Path) -> Result<Instance, InputError> {
        let file = path.display().to_string();
        let text = read_text(path)?;
        let problem = Problem::from_yaml(&text, &file)?;
        let value: serde_yaml_ng::Value =
            serde_yaml_ng::from_str(&text).map_err(|e| InputError::Syntax {
                file: file.clone(),
                message: e.to_string(),
            })?;
        let section = value.get("generation").cloned().ok_or_else(|| {
            InputError::field(
                &file,
                "generation",
                "missing: not a generated instance (see `dbtrain instances`)",
            )
        })?;
        let generation: GenerationInfo = serde_yaml_ng::from_value(section)
            .map_err(|e| InputError::field(&file, "generation", e.to_string()))?;
        generation.params.check(&file, "generation.params.")?;
        Ok(Instance {
            problem,
            generation,
        })
    }
}
