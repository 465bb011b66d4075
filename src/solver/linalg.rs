//! Dense LU with partial pivoting for the small Newton matrices of the integrator.

/// LU factors of an N×N matrix, in place, with the row permutation.
pub struct Lu<const N: usize> {
    a: [[f64; N]; N],
    perm: [usize; N],
}

impl<const N: usize> Lu<N> {
    /// Factors `a`; `None` when it is singular to working precision or not finite.
    pub fn factor(mut a: [[f64; N]; N]) -> Option<Self> {
        let mut perm = [0; N];
        for k in 0..N {
            let p = (k..N).max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))?;
            if a[p][k] == 0.0 || !a[p][k].is_finite() {
                return None;
            }
            a.swap(k, p);
            perm[k] = p;
            let (top, bottom) = a.split_at_mut(k + 1);
            let pivot_row = &top[k];
            for row in bottom {
                let f = row[k] / pivot_row[k];
                row[k] = f;
                for (x, &y) in row[k + 1..].iter_mut().zip(&pivot_row[k + 1..]) {
                    *x -= f * y;
                }
            }
        }
        Some(Lu { a, perm })
    }

    /// Solves A x = b in place.
    pub fn solve(&self, b: &mut [f64; N]) {
        for k in 0..N {
            b.swap(k, self.perm[k]);
        }
        for i in 0..N {
            for j in 0..i {
                b[i] -= self.a[i][j] * b[j];
            }
        }
        for i in (0..N).rev() {
            for j in i + 1..N {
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
        Lu::factor(a).expect("regular").solve(&mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-12);
        }
        assert!(Lu::factor([[1.0, 2.0], [2.0, 4.0]]).is_none());
    }
}
