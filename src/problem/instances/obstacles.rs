//! Obstacles of a random map: boxes of random sides at uniform random centres, added until the
//! exact area of their union reaches the target density; the box that would overshoot is shrunk
//! onto the target, so that a map's density is what was asked for, not a sum that counts overlaps
//! twice.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::geometry::{clipped_box, union_area};
use crate::problem::Obstacle;

/// Most boxes per map: keeps the union computation cheap.
const MAX_OBSTACLES: usize = 4096;
/// A box that overshoots the target density by more than this is shrunk.
const DENSITY_OVERSHOOT: f64 = 0.01;

/// Boxes at uniform random centres, added until their union covers `target` of the map; a box
/// that would overshoot by more than `DENSITY_OVERSHOOT` is shrunk about its centre (bisection on
/// its scale) so that the density lands in [target, target + DENSITY_OVERSHOOT].
pub(super) fn place_obstacles(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::rng_for;

    fn on_millimetres(v: f64) -> bool {
        (v * 1e3 - (v * 1e3).round()).abs() < 1e-6
    }

    #[test]
    fn density_lands_in_the_band_with_boxes_inside_the_map() {
        for (i, (size, target, sides)) in [
            ([5.0, 5.0], 0.1, [0.3, 1.5]),
            ([9.3, 6.1], 0.4, [0.3, 1.5]),
            ([4.0, 7.5], 0.65, [1.0, 3.0]),
            ([20.0, 3.0], 0.25, [0.05, 0.2]),
        ]
        .into_iter()
        .enumerate()
        {
            let obstacles = place_obstacles(&mut rng_for(21, i as u64), size, target, sides)
                .expect("reachable density");
            let density = union_area(&obstacles, [0.0; 2], size) / (size[0] * size[1]);
            assert!(
                density >= target - 1e-9 && density <= target + DENSITY_OVERSHOOT + 1e-9,
                "map {i}: density {density} for target {target}"
            );
            for o in &obstacles {
                for (k, &side) in size.iter().enumerate() {
                    assert!(o.size[k] >= 1e-3 - 1e-9, "map {i}: {o:?}");
                    assert!(o.size[k] <= sides[1] + 1e-9, "map {i}: {o:?}");
                    assert!(o.center[k] - 0.5 * o.size[k] >= -1e-9, "map {i}: {o:?}");
                    assert!(
                        o.center[k] + 0.5 * o.size[k] <= side + 1e-9,
                        "map {i}: {o:?}"
                    );
                    assert!(on_millimetres(o.size[k]), "map {i}: {o:?}");
                }
            }
        }
    }

    #[test]
    fn placement_is_deterministic_and_stops_at_zero() {
        let draw = |seed| place_obstacles(&mut rng_for(seed, 0), [6.0, 6.0], 0.3, [0.3, 1.5]);
        assert_eq!(draw(4).unwrap(), draw(4).unwrap());
        assert_ne!(draw(4).unwrap(), draw(5).unwrap());
        let none = place_obstacles(&mut rng_for(4, 0), [6.0, 6.0], 0.0, [0.3, 1.5]).unwrap();
        assert!(none.is_empty());
    }

    #[test]
    fn a_density_out_of_reach_of_the_box_count_is_an_error() {
        // 0.85 of 100 m × 40 m in boxes of at most 5 cm × 5 cm takes over a million boxes.
        let err =
            place_obstacles(&mut rng_for(1, 0), [100.0, 40.0], 0.85, [0.05, 0.05]).unwrap_err();
        assert!(err.contains("more than 4096 boxes"), "{err}");
    }
}
