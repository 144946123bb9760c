//! Windows of a solution: the pieces of one length that become dataset rows.

use rand::RngExt;

/// Start steps of the windows of `len` actions in a solution of `steps` actions: consecutive,
/// non-overlapping windows from a random offset in [0, len), plus one aligned to the start and
/// one aligned to the end where the offset leaves a remainder, so that every step is covered
/// (only those two may overlap a neighbour). None when the solution is shorter than `len`.
pub fn window_starts(steps: usize, len: usize, rng: &mut impl rand::Rng) -> Vec<usize> {
    if len == 0 || steps < len {
        return Vec::new();
    }
    let offset = rng.random_range(0..len.min(steps - len + 1));
    let mut starts = Vec::with_capacity(steps / len + 2);
    if offset > 0 {
        starts.push(0);
    }
    let mut k = offset;
    while k + len <= steps {
        starts.push(k);
        k += len;
    }
    if starts.last().is_some_and(|&last| last + len < steps) {
        starts.push(steps - len);
    }
    starts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::rng_for;

    #[test]
    fn windows_cover_every_step_and_overlap_only_at_the_ends() {
        let mut rng = rng_for(1, 0);
        for steps in 0..80 {
            for len in [1, 5, 10, 15, 20] {
                let starts = window_starts(steps, len, &mut rng);
                if steps < len {
                    assert!(starts.is_empty());
                    continue;
                }
                let mut covered = vec![0; steps];
                for &s in &starts {
                    assert!(s + len <= steps);
                    for c in &mut covered[s..s + len] {
                        *c += 1;
                    }
                }
                assert!(covered.iter().all(|&c| c >= 1), "{steps} {len} {starts:?}");
                assert!(starts.windows(2).all(|w| w[0] < w[1]));
                // Interior windows are disjoint: overlaps only involve the first or last.
                if starts.len() > 2 {
                    for pair in starts[1..starts.len() - 1].windows(2) {
                        assert!(pair[0] + len <= pair[1]);
                    }
                }
            }
        }
    }
}
