//! A symmetric positive definite banded system: the normal equations of a trajectory, where
//! each step couples only its neighbours. Solved by a banded Cholesky factorization, O(N·b²) for
//! N unknowns and b sub-diagonals.

/// The banded matrix B (`bandwidth` sub-diagonals) and a right-hand side, assembled in place.
pub(super) struct Band {
    n: usize,
    bandwidth: usize,
    /// Row i holds B[i][i−bandwidth..=i]: `band[i·(bandwidth+1) + (i−j)]` is B[i][j].
    band: Vec<f64>,
    /// One column of the factor below its diagonal (`factor`'s scratch).
    column: Vec<f64>,
    /// 1 / L[i][i] once factored: the substitutions multiply rather than divide.
    inverse_diagonal: Vec<f64>,
    /// Right-hand side.
    pub(super) rhs: Vec<f64>,
}

impl Band {
    /// A zero system with `n` unknowns.
    pub(super) fn new(n: usize, bandwidth: usize) -> Self {
        Band {
            n,
            bandwidth,
            band: vec![0.0; n * (bandwidth + 1)],
            column: vec![0.0; bandwidth],
            inverse_diagonal: vec![0.0; n],
            rhs: vec![0.0; n],
        }
    }

    /// Sets everything to zero, keeping the shape.
    pub(super) fn clear(&mut self) {
        self.band.fill(0.0);
        self.rhs.fill(0.0);
    }

    /// Adds v to B[i][j] (and so to B[j][i]); |i − j| must be within the band.
    pub(super) fn add(&mut self, i: usize, j: usize, v: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        debug_assert!(i - j <= self.bandwidth, "entry ({i}, {j}) outside the band");
        self.band[i * (self.bandwidth + 1) + (i - j)] += v;
    }

    /// The diagonal entry B[i][i].
    pub(super) fn diagonal(&self, i: usize) -> f64 {
        self.band[i * (self.bandwidth + 1)]
    }

    /// Factors the matrix in place and overwrites the right-hand side with the solution; false
    /// when the matrix is not numerically positive definite.
    pub(super) fn solve(&mut self) -> bool {
        if !self.factor() {
            return false;
        }
        let mut y = std::mem::take(&mut self.rhs);
        self.substitute(&mut y);
        self.rhs = y;
        true
    }

    /// Cholesky B = L Lᵀ in place, L stored over B's band; false when B is not numerically
    /// positive definite. Column by column (right-looking): each column's entries below the
    /// diagonal update the triangle after it with independent multiply-adds, rather than each
    /// entry waiting on a dot product of its own.
    fn factor(&mut self) -> bool {
        let (n, bandwidth, w) = (self.n, self.bandwidth, self.bandwidth + 1);
        let column = &mut self.column;
        for k in 0..n {
            let pivot = self.band[k * w];
            if !(pivot > 0.0 && pivot.is_finite()) {
                return false;
            }
            let diagonal = pivot.sqrt();
            self.band[k * w] = diagonal;
            let inverse = 1.0 / diagonal;
            self.inverse_diagonal[k] = inverse;
            let below = bandwidth.min(n - 1 - k);
            // L[k+t][k] (row k+t keeps it at offset t), t = 1..=below, into `column`.
            for t in 1..=below {
                let entry = &mut self.band[(k + t) * w + t];
                *entry *= inverse;
                column[t - 1] = *entry;
            }
            // B[k+t][k+r] −= L[k+t][k]·L[k+r][k] for 1 ≤ r ≤ t: row k+t's offsets t − r.
            for t in 1..=below {
                let (row, factor) = ((k + t) * w, column[t - 1]);
                for (entry, l) in self.band[row..row + t]
                    .iter_mut()
                    .zip(column[..t].iter().rev())
                {
                    *entry -= factor * l;
                }
            }
        }
        true
    }

    /// Solves L Lᵀ v = v in place with the factor in `band`: forward by rows of L, backward by
    /// its rows too (each solved unknown updates the ones before it), so both walk the band
    /// contiguously.
    fn substitute(&self, v: &mut [f64]) {
        let (n, w) = (self.n, self.bandwidth + 1);
        for i in 0..n {
            let first = i.saturating_sub(self.bandwidth);
            let row = &self.band[i * w + 1..=i * w + (i - first)];
            let known: f64 = row
                .iter()
                .zip(v[first..i].iter().rev())
                .map(|(l, x)| l * x)
                .sum();
            v[i] = (v[i] - known) * self.inverse_diagonal[i];
        }
        for i in (0..n).rev() {
            let vi = v[i] * self.inverse_diagonal[i];
            v[i] = vi;
            let first = i.saturating_sub(self.bandwidth);
            let row = &self.band[i * w + 1..=i * w + (i - first)];
            for (x, l) in v[first..i].iter_mut().rev().zip(row) {
                *x -= l * vi;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random SPD banded matrix, and the dense solve to compare with.
    #[test]
    fn solves_a_band_like_a_dense_solver() {
        let (n, bw) = (12, 3);
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut system = Band::new(n, bw);
        let mut state = 7u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        // Sum of rank-one terms v vᵀ with v supported on a window: SPD with the right shape.
        for start in 0..n {
            let v: Vec<f64> = (0..=bw).map(|_| next()).collect();
            for (a, va) in v.iter().enumerate() {
                let i = start + a;
                if i >= n {
                    continue;
                }
                for (b, vb) in v.iter().enumerate() {
                    let j = start + b;
                    if j >= n || j > i {
                        continue;
                    }
                    system.add(i, j, va * vb);
                    dense[(i, j)] += va * vb;
                    if i != j {
                        dense[(j, i)] += va * vb;
                    }
                }
            }
        }
        for i in 0..n {
            system.add(i, i, 0.1);
            dense[(i, i)] += 0.1;
        }
        let rhs: Vec<f64> = (0..n).map(|_| next()).collect();
        system.rhs.copy_from_slice(&rhs);
        assert!(system.solve());
        let want = dense
            .cholesky()
            .expect("SPD")
            .solve(&nalgebra::DVector::from_vec(rhs));
        for i in 0..n {
            assert!((system.rhs[i] - want[i]).abs() < 1e-9, "{i}");
        }
    }

    #[test]
    fn an_indefinite_matrix_is_refused() {
        let mut system = Band::new(2, 1);
        system.add(0, 0, 1.0);
        system.add(1, 0, 2.0);
        system.add(1, 1, 1.0);
        assert!(!system.solve());
    }
}
