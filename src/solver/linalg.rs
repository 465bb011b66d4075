//! Dense LU with partial pivoting for the small Newton matrices of the integrator.

/// LU factors of the leading n×n block of an N×N array, in place, with the row permutation.
pub struct Lu<const N: usize> {
    a: [[f64; N]; N],
    perm: [usize; N],
    n: usize,
}

impl<const N: usize> Lu<N> {
    /// Factors the leading n×n block of `a` (n ≤ N; the integrator packs the moving states
    /// there); `None` when it is singular to working precision or not finite.
    pub fn factor(mut a: [[f64; N]; N], n: usize) -> Option<Self> {
        let mut perm = [0; N];
        for k in 0..n {
            let p = (k..n).max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))?;
            if a[p][k] == 0.0 || !a[p][k].is_finite() {
                return None;
            }
            a.swap(k, p);
            perm[k] = p;
            let (top, bottom) = a.split_at_mut(k + 1);
            let pivot_row = &top[k];
            for row in &mut bottom[..n - k - 1] {
                let f = row[k] / pivot_row[k];
                row[k] = f;
                for (x, &y) in row[k + 1..n].iter_mut().zip(&pivot_row[k + 1..n]) {
                    *x -= f * y;
                }
            }
        }
        Some(Lu { a, perm, n })
    }

    /// Solves A x = b in place for the leading n entries of b.
    pub fn solve(&self, b: &mut [f64; N]) {
        let n = self.n;
        for k in 0..n {
            b.swap(k, self.perm[k]);
        }
        for i in 0..n {
            for j in 0..i {
                b[i] -= self.a[i][j] * b[j];
            }
        }
        for i in (0..n).rev() {
            for j in i + 1..n {
                b[i] -= self.a[i][j] * b[j];
            }
            b[i] /= self.a[i][i];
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
        Lu::factor(a, 3).expect("regular").solve(&mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-12);
        }
        assert!(Lu::factor([[1.0, 2.0], [2.0, 4.0]], 2).is_none());
        // The leading block only: the rest of the array is ignored.
        let mut c = [4.0, 9.0];
        Lu::factor([[2.0, 7.0], [7.0, f64::NAN]], 1)
            .expect("regular")
            .solve(&mut c);
        assert_eq!(c, [2.0, 9.0]);
    }
}
