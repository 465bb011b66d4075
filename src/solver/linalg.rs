//! Dense LU with partial pivoting for the small Newton matrices of the integrator.

/// Evaluates `$call` with `$k` bound to the block size `$n`, in a copy of its own for each size
/// up to 16 (the loop bounds then known to the compiler: at the sizes of the integrator's
/// blocks the loops' bookkeeping, not the arithmetic, costs the most), with the run-time value
/// beyond.
macro_rules! by_block_size {
    ($n:expr, |$k:ident| $call:expr) => {
        by_block_size!(@ $n, $k, $call, 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
    };
    (@ $n:expr, $k:ident, $call:expr, $($size:literal)*) => {
        match $n {
            $($size => {
                let $k = $size;
                $call
            })*
            $k => $call,
        }
    };
}

/// A scratch N×N matrix whose leading n×n block the caller writes and [`Lu::factor`] then
/// overwrites with its LU factors, in place: no per-step zeroing or copying of the whole array.
#[derive(Clone, Debug)]
pub struct Lu<const N: usize> {
    /// The matrix to factor (leading n×n block only), then its factors; entries outside the
    /// block are never read.
    pub a: [[f64; N]; N],
    perm: [usize; N],
    /// 1/u_kk: the solves multiply where they would divide (a division's latency sits on
    /// the back substitution's critical path, once per row).
    inv_diag: [f64; N],
    n: usize,
    /// A⁻¹ from the factors, once [`Lu::invert`] formed it (`inverted`): a product with it
    /// has no chain of dependent rows, unlike the substitutions.
    inv: [[f64; N]; N],
    inverted: bool,
}

impl<const N: usize> Lu<N> {
    pub fn new() -> Self {
        Lu {
            a: [[0.0; N]; N],
            perm: [0; N],
            inv_diag: [0.0; N],
            n: 0,
            inv: [[0.0; N]; N],
            inverted: false,
        }
    }

    /// Factors the leading n×n block of `a` in place (n ≤ N; the integrator packs the moving
    /// states there); false when it is singular to working precision or not finite, and the
    /// block then holds no usable factors.
    pub fn factor(&mut self, n: usize) -> bool {
        by_block_size!(n, |k| self.factor_n(k))
    }

    #[inline(always)]
    fn factor_n(&mut self, n: usize) -> bool {
        self.inverted = false;
        let a = &mut self.a[..n];
        self.n = n;
        for k in 0..n {
            // The last of the largest |a_ik|; on non-negative floats total_cmp is the order of
            // the bits, so this is the pivot `(k..n).max_by(total_cmp)` picks, in integers.
            let (mut p, mut best) = (k, a[k][k].abs().to_bits());
            for (i, row) in a.iter().enumerate().skip(k + 1) {
                let m = row[k].abs().to_bits();
                if m >= best {
                    (p, best) = (i, m);
                }
            }
            let pivot = f64::from_bits(best); // |a_pk|
            if pivot == 0.0 || !pivot.is_finite() {
                return false;
            }
            // Only the block is swapped: the rest of the rows is stale scratch.
            if p != k {
                let (top, bottom) = a.split_at_mut(p);
                top[k][..n].swap_with_slice(&mut bottom[0][..n]);
            }
            self.perm[k] = p;
            let (top, bottom) = a.split_at_mut(k + 1);
            let pivot_row = &top[k];
            let inv = pivot_row[k].recip();
            self.inv_diag[k] = inv;
            for row in bottom {
                let f = row[k] * inv;
                row[k] = f;
                for (x, &y) in row[k + 1..n].iter_mut().zip(&pivot_row[k + 1..n]) {
                    *x -= f * y;
                }
            }
        }
        true
    }

    /// Forms A⁻¹ from the factors of the last successful [`Lu::factor`] (n substitutions);
    /// [`Lu::solve`] multiplies by it from then on, until the next factorisation.
    pub fn invert(&mut self) {
        if self.inverted {
            return;
        }
        for k in 0..self.n {
            let mut e = [0.0; N];
            e[k] = 1.0;
            self.substitute(&mut e);
            for (row, &v) in self.inv.iter_mut().zip(&e[..self.n]) {
                row[k] = v;
            }
        }
        self.inverted = true;
    }

    #[inline(always)]
    fn inverse_times(&self, b: &mut [f64; N], n: usize) {
        let mut x = [0.0; N];
        for (xi, row) in x[..n].iter_mut().zip(&self.inv[..n]) {
            // Two partial sums: half the dependent additions per row.
            let (mut even, mut odd) = (0.0, 0.0);
            for (pair, bs) in row[..n].chunks(2).zip(b[..n].chunks(2)) {
                even += pair[0] * bs[0];
                if let (Some(r), Some(v)) = (pair.get(1), bs.get(1)) {
                    odd += r * v;
                }
            }
            *xi = even + odd;
        }
        b[..n].copy_from_slice(&x[..n]);
    }

    /// Solves A x = b in place for the leading n entries of b, with the factors of the last
    /// successful [`Lu::factor`]: by the product with A⁻¹ once [`Lu::invert`] formed it (the
    /// same solution to rounding), by substitution before.
    pub fn solve(&self, b: &mut [f64; N]) {
        if self.inverted {
            by_block_size!(self.n, |k| self.inverse_times(b, k))
        } else {
            self.substitute(b)
        }
    }

    /// [`Lu::solve`] by forward and back substitution.
    fn substitute(&self, b: &mut [f64; N]) {
        by_block_size!(self.n, |k| self.solve_n(b, k))
    }

    #[inline(always)]
    fn solve_n(&self, b: &mut [f64; N], n: usize) {
        let (a, b) = (&self.a[..n], &mut b[..n]);
        for (k, &p) in self.perm[..n].iter().enumerate() {
            b.swap(k, p);
        }
        // By columns: once an entry is known, it is taken out of all the rows below (above)
        // it at once, so the rows' updates are independent and only one multiply-subtract per
        // row lies on the critical path (a row-by-row dot product chains all of its terms).
        for j in 0..n {
            let y = b[j];
            for (bi, row) in b[j + 1..].iter_mut().zip(&a[j + 1..]) {
                *bi -= row[j] * y;
            }
        }
        for j in (0..n).rev() {
            let y = b[j] * self.inv_diag[j];
            b[j] = y;
            for (bi, row) in b[..j].iter_mut().zip(a) {
                *bi -= row[j] * y;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_pivoting_system() {
        let a = [[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1e-9]];
        let x = [1.0, -2.0, 3.0];
        let mut b = [0.0; 3];
        for i in 0..3 {
            b[i] = (0..3).map(|j| a[i][j] * x[j]).sum();
        }
        let mut lu = Lu::new();
        lu.a = a;
        assert!(lu.factor(3), "regular");
        lu.solve(&mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-12);
        }
        let mut singular = Lu::new();
        singular.a = [[1.0, 2.0], [2.0, 4.0]];
        assert!(!singular.factor(2));
        // The leading block only: the rest of the array (stale scratch) is ignored.
        let mut block = Lu::new();
        block.a = [[2.0, 7.0], [7.0, f64::NAN]];
        assert!(block.factor(1), "regular");
        let mut c = [4.0, 9.0];
        block.solve(&mut c);
        assert_eq!(c, [2.0, 9.0]);
        assert_eq!(block.a[0][1], 7.0);
    }

    #[test]
    fn the_inverse_solves_as_the_factors_do() {
        let a = [
            [4.0, -2.0, 1.0, 0.5],
            [3.0, 6.0, -4.0, 2.0],
            [2.0, 1.0, 8.0, -1.0],
            [0.1, 0.0, 1.0, 3.0],
        ];
        let mut lu = Lu::new();
        lu.a = a;
        assert!(lu.factor(4));
        let mut b1 = [1.0, -2.0, 0.5, 3.0];
        let mut b2 = b1;
        lu.solve(&mut b1);
        lu.invert();
        lu.solve(&mut b2);
        for i in 0..4 {
            assert!(
                (b1[i] - b2[i]).abs() <= 1e-15 * b1[i].abs().max(1.0),
                "{b1:?} {b2:?}"
            );
            let r: f64 = (0..4).map(|j| a[i][j] * b2[j]).sum();
            assert!((r - [1.0, -2.0, 0.5, 3.0][i]).abs() < 1e-14);
        }
    }

    #[test]
    fn pivots_on_the_last_of_equal_magnitudes() {
        // As `max_by` on |a_ik| does, which the integer comparison replaced.
        let mut lu = Lu::new();
        lu.a = [[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [0.5, -2.0, 2.0]];
        assert!(lu.factor(3), "regular");
        assert_eq!(lu.perm, [1, 2, 2]);
    }
}
