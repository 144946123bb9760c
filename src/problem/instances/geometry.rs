//! Exact planar geometry of the instance generator: the area of a union of boxes (the obstacle
//! density), boxes clipped to the map, and the rounding to millimetres and milliradians that makes
//! the written file hold exactly the instance that was checked.

use crate::problem::Obstacle;

/// Area (m²) of the union of `boxes`, each clipped to the rectangle `[clip_min, clip_max]`.
///
/// Exact: the x coordinates of the box edges cut the plane into slabs (coordinate compression),
/// and in each slab the covered length in y is the merged union of the spanning boxes' intervals.
/// Overlaps count once, unlike the paper's reference code. Boxes outside the rectangle and empty
/// boxes contribute nothing. Non-finite numbers are not rejected (an infinite side is clipped, and
/// `f64::max` and `min` turn a NaN edge into the clip bound), so callers pass finite boxes.
/// O(n² log n) for n boxes.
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

/// Rounds a length (m) to millimetres or an angle (rad) to milliradians.
pub(super) fn round_milli(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

/// The box with corners `lo`, `hi` clipped to the map `[0, size]` and rounded to millimetres;
/// None when less than a millimetre of it is inside.
pub(super) fn clipped_box(lo: [f64; 2], hi: [f64; 2], size: [f64; 2]) -> Option<Obstacle> {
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

#[cfg(test)]
mod tests {
    use super::super::test_maps::rect;
    use super::*;

    fn area(boxes: &[Obstacle]) -> f64 {
        union_area(boxes, [0.0, 0.0], [10.0, 10.0])
    }

    #[test]
    fn union_area_counts_overlaps_once() {
        assert_eq!(area(&[]), 0.0);
        assert_eq!(area(&[rect(1.0, 1.0, 3.0, 2.0)]), 2.0);
        // Disjoint: the sum.
        assert_eq!(
            area(&[rect(1.0, 1.0, 2.0, 2.0), rect(4.0, 4.0, 6.0, 7.0)]),
            7.0
        );
        // Two 2 × 2 squares overlapping in a 1 × 1 square: 4 + 4 − 1.
        assert_eq!(
            area(&[rect(0.0, 0.0, 2.0, 2.0), rect(1.0, 1.0, 3.0, 3.0)]),
            7.0
        );
        // A box inside another adds nothing; the same box twice counts once.
        assert_eq!(
            area(&[rect(0.0, 0.0, 4.0, 4.0), rect(1.0, 1.0, 2.0, 3.0)]),
            16.0
        );
        assert_eq!(
            area(&[rect(1.0, 1.0, 2.0, 2.0), rect(1.0, 1.0, 2.0, 2.0)]),
            1.0
        );
        // A plus sign: 3 × 1 and 1 × 3 crossing in the middle square.
        assert_eq!(
            area(&[rect(0.0, 1.0, 3.0, 2.0), rect(1.0, 0.0, 2.0, 3.0)]),
            5.0
        );
        // Edge-sharing boxes: no overlap, no gap.
        assert_eq!(
            area(&[rect(0.0, 0.0, 1.0, 1.0), rect(1.0, 0.0, 2.0, 1.0)]),
            2.0
        );
    }

    #[test]
    fn union_area_clips_to_the_rectangle_and_skips_degenerate_boxes() {
        // Half of a 2 × 2 box sticks out on the left, a quarter of another out of the corner.
        let boxes = [rect(-1.0, 2.0, 1.0, 4.0), rect(9.0, 9.0, 11.0, 11.0)];
        assert_eq!(area(&boxes), 2.0 + 1.0);
        // Clipping to a window inside one box gives the window.
        assert_eq!(
            union_area(&[rect(0.0, 0.0, 4.0, 4.0)], [1.0, 1.5], [2.0, 3.5]),
            2.0
        );
        // Outside the rectangle, or empty: nothing.
        let nothing = [
            rect(11.0, 0.0, 12.0, 1.0),
            rect(3.0, 3.0, 3.0, 5.0),
            rect(2.0, 6.0, 1.0, 7.0),
        ];
        assert_eq!(area(&nothing), 0.0);
    }

    #[test]
    fn rounding_is_to_the_nearest_thousandth() {
        assert_eq!(round_milli(1.23449), 1.234);
        assert_eq!(round_milli(1.2346), 1.235);
        assert_eq!(round_milli(-0.0004), 0.0);
        assert_eq!(round_milli(-4.56789), -4.568);
        assert_eq!(round_milli(7.0), 7.0);
    }

    #[test]
    fn clipped_box_clips_to_the_map_and_rounds() {
        let size = [5.0, 4.0];
        // Inside: unchanged up to the millimetre.
        let b = clipped_box([1.0, 1.0], [2.5, 1.75], size).unwrap();
        assert_eq!((b.center, b.size), ([1.75, 1.375], [1.5, 0.75]));
        // Past the lower-left and upper-right corners: cut at the map's edges.
        let b = clipped_box([-1.0, 3.0], [0.5, 6.0], size).unwrap();
        assert_eq!((b.center, b.size), ([0.25, 3.5], [0.5, 1.0]));
        // Corners off the millimetre grid land on it; the centre lies on tenths of a millimetre.
        let b = clipped_box([1.00049, 2.0], [1.0031, 2.0011], size).unwrap();
        assert_eq!(b.size, [0.003, 0.001]);
        assert_eq!(b.center, [1.0015, 2.0005]);
        // Less than a millimetre inside, or entirely outside: None.
        assert!(clipped_box([4.9996, 1.0], [6.0, 2.0], size).is_none());
        assert!(clipped_box([1.0, 1.0], [1.0004, 2.0], size).is_none());
        assert!(clipped_box([6.0, 1.0], [7.0, 2.0], size).is_none());
        assert!(clipped_box([1.0, -2.0], [2.0, -1.0], size).is_none());
    }
}
