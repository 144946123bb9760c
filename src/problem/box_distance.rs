//! The signed distance between a robot's footprint box (any heading) and an axis-aligned
//! obstacle box, in closed form: the four separating axes of two rectangles give the
//! penetration depth when they overlap, and the vertex–edge pairs give the gap when they do
//! not. It answers the trajectory optimizer's queries (tens of thousands per call) several
//! times faster than the general GJK/EPA, with the same distance, normal and witness point;
//! `tests/collision.rs` compares the two.

/// A contact between the footprint box A and an obstacle box B, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct BoxContact {
    /// Gap (m) when apart, minus the penetration depth when overlapping.
    pub(super) distance: f64,
    /// Unit normal from A towards B.
    pub(super) normal: [f64; 2],
    /// Witness point on A's boundary.
    pub(super) point: [f64; 2],
}

/// A rectangle: centre, unit axes, half side lengths along them.
struct Rect {
    center: [f64; 2],
    axes: [[f64; 2]; 2],
    half: [f64; 2],
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

impl Rect {
    /// Corners, counter-clockwise.
    fn vertices(&self) -> [[f64; 2]; 4] {
        let [c, [ux, uy], [vx, vy]] = [self.center, self.axes[0], self.axes[1]];
        let [hu, hv] = self.half;
        let corner = |su: f64, sv: f64| {
            [
                c[0] + su * hu * ux + sv * hv * vx,
                c[1] + su * hu * uy + sv * hv * vy,
            ]
        };
        [
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
        ]
    }

    /// The interval of the rectangle projected on the unit direction n.
    fn projection(&self, n: [f64; 2]) -> (f64, f64) {
        let centre = dot(self.center, n);
        let reach =
            self.half[0] * dot(self.axes[0], n).abs() + self.half[1] * dot(self.axes[1], n).abs();
        (centre - reach, centre + reach)
    }

    /// The point of the rectangle nearest to p.
    fn clamp(&self, p: [f64; 2]) -> [f64; 2] {
        let d = [p[0] - self.center[0], p[1] - self.center[1]];
        let (mut out, [u, v]) = (self.center, self.axes);
        for (axis, half) in [(u, self.half[0]), (v, self.half[1])] {
            let t = dot(d, axis).clamp(-half, half);
            out = [out[0] + t * axis[0], out[1] + t * axis[1]];
        }
        out
    }

    /// The mean of the corners farthest along n (a whole edge when it faces n).
    fn support(&self, n: [f64; 2]) -> [f64; 2] {
        let vertices = self.vertices();
        let best = vertices.iter().map(|v| dot(*v, n)).fold(f64::MIN, f64::max);
        let tolerance = 1e-12 * (1.0 + best.abs());
        let (mut sum, mut count) = ([0.0, 0.0], 0.0);
        for v in vertices.iter().filter(|v| dot(**v, n) >= best - tolerance) {
            sum = [sum[0] + v[0], sum[1] + v[1]];
            count += 1.0;
        }
        [sum[0] / count, sum[1] / count]
    }
}

/// The contact between the box at `center` whose heading has sine and cosine `sin_cos` and
/// half extents `half`, and the axis-aligned box `obstacle_center` ± `obstacle_half`; None
/// when they are more than `prediction` (m) apart.
pub(super) fn box_contact(
    center: [f64; 2],
    (sin, cos): (f64, f64),
    half: [f64; 2],
    obstacle_center: [f64; 2],
    obstacle_half: [f64; 2],
    prediction: f64,
) -> Option<BoxContact> {
    let a = Rect {
        center,
        axes: [[cos, sin], [-sin, cos]],
        half,
    };
    let b = Rect {
        center: obstacle_center,
        axes: [[1.0, 0.0], [0.0, 1.0]],
        half: obstacle_half,
    };
    // Separating-axis test over both boxes' edge normals: the largest separation, its axis
    // oriented from A to B, and which box the axis belongs to.
    let mut deepest = (f64::NEG_INFINITY, [0.0, 0.0], false);
    for (axis, of_a) in [
        (a.axes[0], true),
        (a.axes[1], true),
        (b.axes[0], false),
        (b.axes[1], false),
    ] {
        let ((a_lo, a_hi), (b_lo, b_hi)) = (a.projection(axis), b.projection(axis));
        let (ahead, behind) = (b_lo - a_hi, a_lo - b_hi);
        let (separation, normal) = if ahead >= behind {
            (ahead, axis)
        } else {
            (behind, [-axis[0], -axis[1]])
        };
        if separation > deepest.0 {
            deepest = (separation, normal, of_a);
        }
    }
    let (separation, normal, of_a) = deepest;
    if separation > prediction {
        return None; // the exact gap is at least the separation along any axis
    }
    if separation <= 0.0 {
        let depth = -separation;
        let point = if of_a {
            // B's deepest corner lifted onto A's face.
            let v = b.support([-normal[0], -normal[1]]);
            [v[0] + depth * normal[0], v[1] + depth * normal[1]]
        } else {
            a.support(normal)
        };
        return Some(BoxContact {
            distance: separation,
            normal,
            point,
        });
    }
    // Apart: the nearest pair is a corner of one box and the other box (the corner's nearest
    // point on a box is the corner clamped to it, in that box's frame).
    let mut best = (f64::INFINITY, [0.0, 0.0], [0.0, 0.0]);
    for v in a.vertices() {
        let on_b = b.clamp(v);
        let gap = [on_b[0] - v[0], on_b[1] - v[1]];
        if dot(gap, gap) < best.0 {
            best = (dot(gap, gap), v, on_b);
        }
    }
    for v in b.vertices() {
        let on_a = a.clamp(v);
        let gap = [v[0] - on_a[0], v[1] - on_a[1]];
        if dot(gap, gap) < best.0 {
            best = (dot(gap, gap), on_a, v);
        }
    }
    let (squared, on_a, on_b) = best;
    let distance = squared.sqrt();
    if distance > prediction {
        return None;
    }
    let normal = if distance > 1e-12 {
        [
            (on_b[0] - on_a[0]) / distance,
            (on_b[1] - on_a[1]) / distance,
        ]
    } else {
        normal
    };
    Some(BoxContact {
        distance,
        normal,
        point: on_a,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry2d_f64::math::{Pose, Vector};
    use parry2d_f64::query;
    use parry2d_f64::shape::Cuboid;

    /// Distance, normal and the witness point's moment about the box centre (what the
    /// optimizer's gradient uses) agree with parry's GJK/EPA on random pairs, apart and
    /// overlapping.
    #[test]
    fn agrees_with_gjk_and_epa() {
        use rand::RngExt;
        let mut rng = crate::seed::rng_for(7, 0);
        let (mut apart, mut overlapping) = (0, 0);
        for _ in 0..20_000 {
            let center = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            let angle: f64 = rng.random_range(-4.0..4.0);
            let half = [rng.random_range(0.05..0.6), rng.random_range(0.05..0.6)];
            let obstacle_center = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            let obstacle_half = [rng.random_range(0.05..0.8), rng.random_range(0.05..0.8)];
            let ours = box_contact(
                center,
                angle.sin_cos(),
                half,
                obstacle_center,
                obstacle_half,
                f64::MAX,
            )
            .expect("no cutoff");
            let pose = Pose::new(Vector::new(center[0], center[1]), angle);
            let other = Pose::translation(obstacle_center[0], obstacle_center[1]);
            let mut theirs = query::details::contact_support_map_support_map(
                &pose.inv_mul(&other),
                &Cuboid::new(Vector::new(half[0], half[1])),
                &Cuboid::new(Vector::new(obstacle_half[0], obstacle_half[1])),
                f64::MAX,
            )
            .expect("no cutoff");
            theirs.transform_by_mut(&pose, &other);
            let what = format!(
                "box {center:?} {angle} {half:?} obstacle {obstacle_center:?} {obstacle_half:?}"
            );
            assert!(
                (ours.distance - theirs.dist).abs() < 1e-9,
                "{what}: {ours:?} vs {theirs:?}"
            );
            if ours.distance.abs() < 1e-6 {
                continue; // touching: the normal is not unique
            }
            let normal = [theirs.normal1.x, theirs.normal1.y];
            assert!(
                dot(ours.normal, normal) > 1.0 - 1e-9,
                "{what}: {ours:?} vs {theirs:?}"
            );
            let moment =
                |p: [f64; 2], n: [f64; 2]| n[0] * (p[1] - center[1]) - n[1] * (p[0] - center[0]);
            let theirs_moment = moment([theirs.point1.x, theirs.point1.y], normal);
            // A face parallel to the normal has many witness points; then the moments differ
            // by at most the face's half length.
            let parallel_faces = (angle.sin() * angle.cos()).abs() < 1e-9;
            if !parallel_faces {
                assert!(
                    (moment(ours.point, ours.normal) - theirs_moment).abs() < 1e-6,
                    "{what}: {ours:?} vs {theirs:?}"
                );
            }
            if ours.distance > 0.0 {
                apart += 1;
            } else {
                overlapping += 1;
            }
        }
        assert!(
            apart > 1000 && overlapping > 1000,
            "{apart} apart, {overlapping} overlapping"
        );
    }

    /// A pair farther apart than the cutoff gives nothing.
    #[test]
    fn honours_the_cutoff() {
        let far = box_contact(
            [0.0, 0.0],
            0.3f64.sin_cos(),
            [0.5, 0.25],
            [3.0, 0.0],
            [0.5, 0.5],
            0.3,
        );
        assert_eq!(far, None);
        let near = box_contact(
            [0.0, 0.0],
            (0.0, 1.0),
            [0.5, 0.25],
            [1.2, 0.0],
            [0.5, 0.5],
            0.3,
        );
        assert!((near.expect("within the cutoff").distance - 0.2).abs() < 1e-12);
    }
}
