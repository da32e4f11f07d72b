//! Symmetric positive-definite banded matrices of any half-bandwidth, and their Cholesky
//! factor: the normal equations of problems whose unknowns each touch only their neighbours
//! (B-spline control points), solved in `O(n · kd²)` time and `O(n · kd)` memory.

/// A symmetric `n × n` matrix with half-bandwidth `kd` (`A[i][j] = 0` for `|i − j| > kd`), its
/// lower band stored row by row: `band[i · (kd + 1) + d] = A[i][i − d]`, `d = 0 ..= kd`.
#[derive(Debug, Clone, PartialEq)]
pub struct SymmetricBanded {
    n: usize,
    kd: usize,
    band: Vec<f64>,
    factored: bool,
}

impl SymmetricBanded {
    /// The zero matrix of size `n` and half-bandwidth `kd`.
    #[must_use]
    pub fn zeros(n: usize, kd: usize) -> Self {
        Self { n, kd, band: vec![0.0; n * (kd + 1)], factored: false }
    }

    /// Size.
    #[must_use]
    pub fn n(&self) -> usize {
        self.n
    }

    /// Half-bandwidth.
    #[must_use]
    pub fn bandwidth(&self) -> usize {
        self.kd
    }

    /// Sets every entry to zero (and forgets a factorization).
    pub fn clear(&mut self) {
        self.band.fill(0.0);
        self.factored = false;
    }

    /// Copies `other` (same shape) into `self`.
    ///
    /// # Panics
    /// If the shapes differ (a programming error).
    pub fn copy_from(&mut self, other: &Self) {
        assert!(self.n == other.n && self.kd == other.kd, "banded matrices of different shapes");
        self.band.copy_from_slice(&other.band);
        self.factored = other.factored;
    }

    /// `A[i][j] += v` (and so `A[j][i]`; `i == j` adds once).
    ///
    /// # Panics
    /// In debug builds, outside the band.
    #[inline]
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        debug_assert!(i - j <= self.kd && i < self.n, "({i}, {j}) outside the band");
        self.band[i * (self.kd + 1) + (i - j)] += v;
    }

    /// [`SymmetricBanded::add_symmetric_block`] from the upper triangle of the column-major
    /// `block` (`block[a·m + b]` for `b ≤ a`, i.e. the lower triangle of a row-major block):
    /// both the block and the band are then read and written contiguously.
    ///
    /// # Panics
    /// If the block is not square, leaves the matrix or is wider than the band.
    pub fn add_symmetric_block_upper(&mut self, base: usize, block: &[f64], m: usize) {
        assert!(block.len() == m * m && base + m <= self.n && m <= self.kd + 1, "block does not fit the band");
        let w = self.kd + 1;
        for a in 0..m {
            let row = (base + a) * w;
            // band[row + d] for d = a − b: b = a − d, so the band's run 0..=a reads the
            // block's row a backwards.
            let src = &block[a * m..a * m + a + 1];
            for (dst, v) in self.band[row..=row + a].iter_mut().zip(src.iter().rev()) {
                *dst += v;
            }
        }
    }

    /// `A[base + a][base + b] += block[(a, b)]` for the lower triangle of a dense symmetric
    /// `block` (column-major, `m × m`, `m − 1 ≤ kd`) placed on the diagonal at `base`.
    ///
    /// # Panics
    /// If the block is not square, leaves the matrix or is wider than the band.
    pub fn add_symmetric_block(&mut self, base: usize, block: &[f64], m: usize) {
        assert!(block.len() == m * m && base + m <= self.n && m <= self.kd + 1, "block does not fit the band");
        let w = self.kd + 1;
        for a in 0..m {
            let row = (base + a) * w;
            for b in 0..=a {
                self.band[row + (a - b)] += block[b * m + a];
            }
        }
    }

    /// `A[i][j]` (zero outside the band).
    #[must_use]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        if i - j > self.kd { 0.0 } else { self.band[i * (self.kd + 1) + (i - j)] }
    }

    /// The diagonal entry `A[i][i]`.
    #[must_use]
    pub fn diagonal(&self, i: usize) -> f64 {
        self.band[i * (self.kd + 1)]
    }

    /// `y = A x` (before factoring).
    ///
    /// # Panics
    /// If the matrix is factored or the slices have the wrong length (programming errors).
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        assert!(!self.factored, "mul on a factored matrix");
        assert!(x.len() == self.n && y.len() == self.n, "vectors of the wrong length");
        let w = self.kd + 1;
        y.fill(0.0);
        for i in 0..self.n {
            y[i] += self.band[i * w] * x[i];
            for d in 1..=self.kd.min(i) {
                let a = self.band[i * w + d];
                y[i] += a * x[i - d];
                y[i - d] += a * x[i];
            }
        }
    }

    /// Replaces the matrix by its Cholesky factor `L` (`A = L Lᵀ`, same band), in place, in
    /// `O(n · kd²)`. Returns `false` (leaving the matrix partly overwritten) when it is not
    /// positive definite: a pivot not > 0 or not finite.
    pub fn factor(&mut self) -> bool {
        let (n, kd, w) = (self.n, self.kd, self.kd + 1);
        let l = &mut self.band;
        for i in 0..n {
            let k0 = i.saturating_sub(kd);
            let ri = i * w;
            for d in (0..=i.min(kd)).rev() {
                let j = i - d;
                let rj = j * w;
                // Σ L[i][k] L[j][k] over k = k0 .. j: with t = j − k, row i at offset d + t and
                // row j at offset t, t = 1 ..= j − k0 (both contiguous).
                let len = j - k0;
                let (a, b) = (&l[ri + d + 1..ri + d + 1 + len], &l[rj + 1..rj + 1 + len]);
                let sum = l[ri + d] - dot(a, b);
                if d == 0 {
                    if !(sum > 0.0 && sum.is_finite()) {
                        return false;
                    }
                    l[ri] = sum.sqrt();
                } else {
                    l[ri + d] = sum / l[rj];
                }
            }
        }
        self.factored = true;
        true
    }

    /// Solves `A x = b` in place with the factor from [`SymmetricBanded::factor`]:
    /// `O(n · kd)`, no allocation.
    ///
    /// # Panics
    /// If the matrix is not factored or `b` has the wrong length (programming errors).
    pub fn solve_in_place(&self, b: &mut [f64]) {
        assert!(self.factored, "solve before factor");
        assert_eq!(b.len(), self.n, "right-hand side of the wrong length");
        let (n, kd, w, l) = (self.n, self.kd, self.kd + 1, &self.band);
        for i in 0..n {
            let mut s = b[i];
            for k in i.saturating_sub(kd)..i {
                s -= l[i * w + (i - k)] * b[k];
            }
            b[i] = s / l[i * w];
        }
        for i in (0..n).rev() {
            let mut s = b[i];
            for k in i + 1..n.min(i + kd + 1) {
                s -= l[k * w + (k - i)] * b[k];
            }
            b[i] = s / l[i * w];
        }
    }
}

/// `Σ aᵢ bᵢ` over the shorter slice, with four partial sums (so that it vectorizes; the
/// rounding differs from a left-to-right sum in the last bits).
#[must_use]
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut s = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// A random SPD banded matrix and its dense copy.
    fn random(n: usize, kd: usize, seed: u64) -> (SymmetricBanded, DMatrix<f64>) {
        let mut s = seed;
        let mut next = || {
            s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            #[allow(clippy::cast_precision_loss)]
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            u - 0.5
        };
        let mut b = SymmetricBanded::zeros(n, kd);
        let mut dense = DMatrix::zeros(n, n);
        for i in 0..n {
            for j in i.saturating_sub(kd)..i {
                let v = next();
                b.add(i, j, v);
                dense[(i, j)] += v;
                dense[(j, i)] += v;
            }
            #[allow(clippy::cast_precision_loss)]
            let d = 2.0 * kd as f64 + 1.0 + next();
            b.add(i, i, d);
            dense[(i, i)] += d;
        }
        (b, dense)
    }

    #[test]
    fn product_and_solve_match_the_dense_matrix() {
        for (n, kd) in [(1, 0), (5, 4), (7, 2), (40, 9), (30, 29), (12, 30)] {
            let (mut b, dense) = random(n, kd.min(n - 1), 7);
            #[allow(clippy::cast_precision_loss)]
            let x = DVector::from_fn(n, |i, _| (i as f64 * 0.37).sin());
            let mut y = vec![0.0; n];
            b.mul(x.as_slice(), &mut y);
            let y_dense = &dense * &x;
            for i in 0..n {
                assert!((y[i] - y_dense[i]).abs() < 1e-12, "n {n} kd {kd}: A x differs at {i}");
            }
            assert!(b.factor(), "n {n} kd {kd}: not positive definite");
            b.solve_in_place(&mut y);
            for i in 0..n {
                assert!((y[i] - x[i]).abs() < 1e-10, "n {n} kd {kd}: solve differs at {i}: {} vs {}", y[i], x[i]);
            }
        }
    }

    #[test]
    fn an_indefinite_matrix_is_refused() {
        let mut b = SymmetricBanded::zeros(3, 1);
        b.add(0, 0, 1.0);
        b.add(1, 0, 2.0);
        b.add(1, 1, 1.0);
        b.add(2, 2, 1.0);
        assert!(!b.factor());
        let mut nan = SymmetricBanded::zeros(2, 1);
        nan.add(0, 0, f64::NAN);
        assert!(!nan.factor());
    }

    #[test]
    fn a_block_added_from_either_triangle_is_the_same() {
        let (n, kd, m, base) = (9, 4, 4, 3);
        // A symmetric block with distinct entries.
        let block: Vec<f64> = (0..m * m).map(|k| ((k / m).max(k % m) * 10 + (k / m).min(k % m)) as f64).collect();
        let (mut a, mut b) = (SymmetricBanded::zeros(n, kd), SymmetricBanded::zeros(n, kd));
        a.add_symmetric_block(base, &block, m);
        b.add_symmetric_block_upper(base, &block, m);
        for i in 0..n {
            for j in 0..n {
                assert_eq!(a.get(i, j), b.get(i, j), "({i}, {j})");
            }
        }
        assert_eq!(b.get(base + 3, base + 1), 31.0);
    }
}
