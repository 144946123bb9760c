//! A symmetric positive definite system whose matrix is banded except for one dense last row
//! and column: the normal equations of a trajectory, where each step couples only its
//! neighbours and the time scaling s couples every step. Solved by a banded Cholesky
//! factorization and a Schur complement on s, O(N·b²) for N unknowns and b sub-diagonals.

/// The matrix [[B, h], [hᵀ, c]] (B banded with `bandwidth` sub-diagonals, the border h and c
/// only when `bordered`) and a right-hand side, assembled in place.
pub(super) struct BorderedBand {
    n: usize,
    bandwidth: usize,
    /// Row i holds B[i][i−bandwidth..=i]: `band[i·(bandwidth+1) + (i−j)]` is B[i][j].
    band: Vec<f64>,
    border: Vec<f64>,
    corner: f64,
    /// One column of the factor below its diagonal (`factor`'s scratch).
    column: Vec<f64>,
    /// 1 / L[i][i] once factored: the substitutions multiply rather than divide.
    inverse_diagonal: Vec<f64>,
    bordered: bool,
    /// Right-hand side of the banded part, then of the border.
    pub(super) rhs: Vec<f64>,
    pub(super) rhs_border: f64,
}

impl BorderedBand {
    /// A zero system with `n` banded unknowns (plus the border one when `bordered`).
    pub(super) fn new(n: usize, bandwidth: usize, bordered: bool) -> Self {
        BorderedBand {
            n,
            bandwidth,
            band: vec![0.0; n * (bandwidth + 1)],
            border: vec![0.0; n],
            corner: 0.0,
            column: vec![0.0; bandwidth],
            inverse_diagonal: vec![0.0; n],
            bordered,
            rhs: vec![0.0; n],
            rhs_border: 0.0,
        }
    }

    /// Sets everything to zero, keeping the shape.
    pub(super) fn clear(&mut self) {
        self.band.fill(0.0);
        self.border.fill(0.0);
        self.corner = 0.0;
        self.rhs.fill(0.0);
        self.rhs_border = 0.0;
    }

    /// Adds v to B[i][j] (and so to B[j][i]); |i − j| must be within the band.
    pub(super) fn add(&mut self, i: usize, j: usize, v: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        debug_assert!(i - j <= self.bandwidth, "entry ({i}, {j}) outside the band");
        self.band[i * (self.bandwidth + 1) + (i - j)] += v;
    }

    /// Adds v to the border entry h[i].
    pub(super) fn add_border(&mut self, i: usize, v: f64) {
        self.border[i] += v;
    }

    /// Adds v to the corner c.
    pub(super) fn add_corner(&mut self, v: f64) {
        self.corner += v;
    }

    /// The diagonal entry B[i][i].
    pub(super) fn diagonal(&self, i: usize) -> f64 {
        self.band[i * (self.bandwidth + 1)]
    }

    /// The corner c.
    pub(super) fn corner(&self) -> f64 {
        self.corner
    }

    /// Factors the matrix in place and overwrites the right-hand sides with the solution;
    /// false when the matrix is not numerically positive definite. The border unknown's step
    /// is held to |s| ≤ `border_limit` by adding to the corner just enough (a trust region on s
    /// alone: the banded unknowns still take their best step given s's).
    pub(super) fn solve(&mut self, border_limit: f64) -> bool {
        if !self.factor() {
            return false;
        }
        let mut y = std::mem::take(&mut self.rhs);
        self.substitute(&mut y);
        if self.bordered {
            // Schur complement on s: B y = r, B z = h, (c − hᵀz) s = r_s − hᵀy.
            let mut z = self.border.clone();
            self.substitute(&mut z);
            let h = &self.border;
            let schur = self.corner - h.iter().zip(&z).map(|(a, b)| a * b).sum::<f64>();
            if !(schur > 0.0 && schur.is_finite()) {
                self.rhs = y;
                return false;
            }
            let reduced = self.rhs_border - h.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>();
            let s = reduced / schur.max(reduced.abs() / border_limit);
            for (yi, zi) in y.iter_mut().zip(&z) {
                *yi -= zi * s;
            }
            self.rhs_border = s;
        }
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

    /// A random SPD matrix with the band-plus-border shape, and the dense solve to compare with.
    #[test]
    fn solves_a_bordered_band_like_a_dense_solver() {
        let (n, bw) = (12, 3);
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n + 1, n + 1);
        let mut system = BorderedBand::new(n, bw, true);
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
            let last = next();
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
                system.add_border(i, va * last);
                dense[(i, n)] += va * last;
                dense[(n, i)] += va * last;
            }
            system.add_corner(last * last);
            dense[(n, n)] += last * last;
        }
        for i in 0..n {
            system.add(i, i, 0.1);
            dense[(i, i)] += 0.1;
        }
        system.add_corner(0.1);
        dense[(n, n)] += 0.1;
        let rhs: Vec<f64> = (0..=n).map(|_| next()).collect();
        system.rhs.copy_from_slice(&rhs[..n]);
        system.rhs_border = rhs[n];
        assert!(system.solve(f64::INFINITY));
        let want = dense
            .cholesky()
            .expect("SPD")
            .solve(&nalgebra::DVector::from_vec(rhs));
        for i in 0..n {
            assert!((system.rhs[i] - want[i]).abs() < 1e-9, "{i}");
        }
        assert!((system.rhs_border - want[n]).abs() < 1e-9);
    }

    #[test]
    fn an_indefinite_matrix_is_refused() {
        let mut system = BorderedBand::new(2, 1, false);
        system.add(0, 0, 1.0);
        system.add(1, 0, 2.0);
        system.add(1, 1, 1.0);
        assert!(!system.solve(f64::INFINITY));
    }
}
