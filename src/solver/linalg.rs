//! The LU of the integrator's small Newton matrices: nalgebra's LU with partial pivoting, on a
//! fixed-size matrix of the size of the block being factored.

use nalgebra::{Const, SMatrix, SVector, LU};

/// The largest block [`Lu`] factors. nalgebra's fixed-size LU takes its size as a type, and the
/// integrator packs W to the moving states, whose number it knows only at run time: each size
/// up to this one is a type of its own, chosen per factorisation (the model has 31 states).
pub const MAX_BLOCK: usize = 32;

macro_rules! block_sizes {
    ($($v:ident $k:literal)*) => {
        /// The factors of the last successful [`Lu::factor`], at its block size, and A⁻¹ once
        /// [`Lu::invert`] formed it.
        // One variant per size by design (a box would allocate per factorisation); a
        // factorisation writes it in place rather than moving it.
        #[allow(clippy::large_enum_variant)]
        #[derive(Clone, Debug)]
        enum Factors {
            None,
            $($v(LU<f64, Const<$k>, Const<$k>>, Option<SMatrix<f64, $k, $k>>),)*
        }

        impl<const N: usize> Lu<N> {
            /// Factors the leading n×n block of `a` (the integrator packs the moving states
            /// there); false when it is singular (a zero pivot), not finite, or larger than
            /// N or [`MAX_BLOCK`], and no factors are then held.
            pub fn factor(&mut self, n: usize) -> bool {
                let a = &self.a;
                if n > N {
                    self.factors = Factors::None;
                    return false;
                }
                if !a[..n].iter().all(|row| row[..n].iter().all(|v| v.is_finite())) {
                    self.factors = Factors::None;
                    return false;
                }
                // Written in place: a move of the enum (the size of its largest variant, 16 kB)
                // costs more than factoring the model's blocks does (S2: +5 % instructions).
                match n {
                    $($k => {
                        self.factors = Factors::$v(
                            LU::new(SMatrix::<f64, $k, $k>::from_fn(|i, j| a[i][j])),
                            None,
                        );
                        if let Factors::$v(lu, _) = &self.factors {
                            // A finite block whose elimination overflows gives non-finite
                            // stages, which the integrator rejects as it does a singular W.
                            if lu.is_invertible() {
                                return true;
                            }
                        }
                    })*
                    _ => {}
                }
                self.factors = Factors::None;
                false
            }

            /// Forms A⁻¹ from the factors of the last successful [`Lu::factor`]; [`Lu::solve`]
            /// multiplies by it from then on, until the next factorisation.
            pub fn invert(&mut self) {
                match &mut self.factors {
                    Factors::None => {}
                    $(Factors::$v(lu, inv) => {
                        if inv.is_none() {
                            *inv = lu.try_inverse();
                        }
                    })*
                }
            }

            /// Solves A x = b in place for the leading n entries of b, with the factors of the
            /// last successful [`Lu::factor`]: by the product with A⁻¹ once [`Lu::invert`]
            /// formed it (the same solution to rounding), by substitution before. With no
            /// factors held, b is left as it is.
            pub fn solve(&self, b: &mut [f64; N]) {
                match &self.factors {
                    Factors::None => {}
                    $(Factors::$v(lu, inv) => {
                        let mut x = SVector::<f64, $k>::from_column_slice(&b[..$k]);
                        match inv {
                            Some(inv) => x = inv * x,
                            None => {
                                lu.solve_mut(&mut x);
                            }
                        }
                        b[..$k].copy_from_slice(x.as_slice());
                    })*
                }
            }
        }
    };
}

block_sizes!(
    S1 1 S2 2 S3 3 S4 4 S5 5 S6 6 S7 7 S8 8 S9 9 S10 10 S11 11 S12 12 S13 13 S14 14 S15 15 S16 16
    S17 17 S18 18 S19 19 S20 20 S21 21 S22 22 S23 23 S24 24 S25 25 S26 26 S27 27 S28 28 S29 29
    S30 30 S31 31 S32 32
);

/// A scratch N×N matrix whose leading n×n block the caller writes and [`Lu::factor`] then
/// factors: no per-step zeroing or copying of the whole array.
#[derive(Clone, Debug)]
pub struct Lu<const N: usize> {
    /// The matrix to factor (leading n×n block only; entries outside the block are never
    /// read); [`Lu::factor`] copies the block into nalgebra's storage and leaves it as it is.
    pub a: [[f64; N]; N],
    factors: Factors,
}

impl<const N: usize> Lu<N> {
    pub fn new() -> Self {
        const { assert!(N <= MAX_BLOCK, "a system of more states than Lu factors") };
        Lu {
            a: [[0.0; N]; N],
            factors: Factors::None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn residual<const N: usize>(a: &[[f64; N]; N], n: usize, x: &[f64; N], b: &[f64; N]) -> f64 {
        (0..n)
            .map(|i| ((0..n).map(|j| a[i][j] * x[j]).sum::<f64>() - b[i]).abs())
            .fold(0.0, f64::max)
    }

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
        let mut not_finite = Lu::new();
        not_finite.a = [[1.0, f64::INFINITY], [2.0, 4.0]];
        assert!(!not_finite.factor(2));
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
        }
        assert!(residual(&a, 4, &b2, &[1.0, -2.0, 0.5, 3.0]) < 1e-14);
    }

    #[test]
    fn every_block_size_up_to_the_largest_is_solved() {
        // Diagonally dominant but for a first pivot of 1e-9, which is taken from below.
        let mut lu = Lu::<MAX_BLOCK>::new();
        for n in 1..=MAX_BLOCK {
            let mut a: [[f64; MAX_BLOCK]; MAX_BLOCK] = std::array::from_fn(|i| {
                std::array::from_fn(|j| match (i < n && j < n, i == j) {
                    (false, _) => f64::NAN,
                    (true, true) => 4.0,
                    (true, false) => 1.0 / (1.0 + i.abs_diff(j) as f64),
                })
            });
            a[0][0] = 1e-9;
            let mut b = [0.0; MAX_BLOCK];
            for (i, bi) in b[..n].iter_mut().enumerate() {
                *bi = 1.0 + i as f64;
            }
            lu.a = a;
            assert!(lu.factor(n), "regular at n = {n}");
            for invert in [false, true] {
                if invert {
                    lu.invert();
                }
                let mut x = b;
                lu.solve(&mut x);
                assert!(
                    residual(&a, n, &x, &b) < 1e-13,
                    "n = {n}, inverted: {invert}"
                );
                assert!(x[n..].iter().zip(&b[n..]).all(|(x, b)| x == b));
            }
        }
        assert!(!lu.factor(MAX_BLOCK + 1), "beyond the largest block");
    }
}
