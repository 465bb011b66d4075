//! Forward-mode automatic differentiation: the model's right-hand side is written once, generic
//! over [`Real`], and evaluated either on `f64` (the simulation) or on [`Dual`] (value plus `K`
//! directional derivatives: the Jacobian of the integrator and fmi2GetDirectionalDerivative).
//!
//! Why not the `num-dual` crate: its generic trait has no way to hand in a derivative computed
//! by hand, which this model needs twice — the chamber pressure is the root of an implicit
//! equation (dp/ds from the implicit-function theorem, not from differentiating 60 Newton
//! iterations) and the orifice law's √|Δp| has a finite limit slope at Δp = 0 that the chain
//! rule through `sqrt` turns into 0·∞. [`Real::chain`] and [`Real::lin`] carry such known
//! partial derivatives. It would also bring nalgebra into the FMU for a 150-line type.
//!
//! Branches (`if a > b`) compare values only, so a dual evaluation follows the same piecewise
//! branch as the f64 one and yields the derivative of that smooth piece — the Jacobian the
//! integrator and model exchange (whose modes are frozen between events) need.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real number the model can be evaluated on: `f64`, or a [`Dual`] carrying derivatives.
/// Comparisons look at the value only.
pub trait Real:
    Copy
    + Debug
    + PartialOrd
    + PartialOrd<f64>
    + PartialEq<f64>
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign<f64>
{
    /// The value.
    fn re(self) -> f64;
    /// A constant (all derivatives 0).
    fn cst(v: f64) -> Self;
    /// f(self) for a scalar function whose value `value` = f(re) and slope `slope` = f'(re)
    /// the caller computed.
    fn chain(self, value: f64, slope: f64) -> Self;
    /// f(a, b, …) with value `value` and partial derivatives ∂f/∂a, ∂f/∂b, … given beside
    /// each argument.
    fn lin<const J: usize>(value: f64, parts: [(Self, f64); J]) -> Self;
    /// [`Real::chain`] with the slope computed only when a derivative is carried (the f64
    /// simulation skips it).
    fn chain_with(self, value: f64, slope: impl FnOnce() -> f64) -> Self;
    /// [`Real::lin`] with the partials computed only when derivatives are carried.
    fn lin_with<const J: usize>(
        value: f64,
        args: [Self; J],
        parts: impl FnOnce() -> [f64; J],
    ) -> Self;

    fn exp(self) -> Self {
        let e = Real::exp(self.re());
        self.chain(e, e)
    }
    fn exp_m1(self) -> Self {
        let x = self.re();
        self.chain(Real::exp_m1(x), Real::exp(x))
    }
    fn ln(self) -> Self {
        let x = self.re();
        self.chain(Real::ln(x), 1.0 / x)
    }
    fn ln_1p(self) -> Self {
        let x = self.re();
        self.chain(Real::ln_1p(x), 1.0 / (1.0 + x))
    }
    fn sqrt(self) -> Self {
        let r = self.re().sqrt();
        self.chain(r, 0.5 / r)
    }
    fn tanh(self) -> Self {
        let t = Real::tanh(self.re());
        self.chain(t, 1.0 - t * t)
    }
    fn sin(self) -> Self {
        let x = self.re();
        self.chain(Real::sin(x), Real::cos(x))
    }
    fn cos(self) -> Self {
        let x = self.re();
        self.chain(Real::cos(x), -Real::sin(x))
    }
    fn powi(self, n: i32) -> Self {
        let x = self.re();
        let slope = if n == 0 {
            0.0
        } else {
            f64::from(n) * x.powi(n - 1)
        };
        self.chain(x.powi(n), slope)
    }
    fn powf(self, n: f64) -> Self {
        let x = self.re();
        self.chain(Real::powf(x, n), n * Real::powf(x, n - 1.0))
    }
    fn recip(self) -> Self {
        let x = self.re();
        self.chain(1.0 / x, -1.0 / (x * x))
    }
    fn abs(self) -> Self {
        let x = self.re();
        self.chain(x.abs(), if x < 0.0 { -1.0 } else { 1.0 })
    }
    /// ±1 (a constant) as f64::signum.
    fn signum(self) -> Self {
        Self::cst(self.re().signum())
    }
    /// |self| with the sign of `sign` (whose own derivative does not enter).
    fn copysign(self, sign: f64) -> Self {
        let x = self.re();
        let flip = x.is_sign_negative() != sign.is_sign_negative();
        self.chain(x.copysign(sign), if flip { -1.0 } else { 1.0 })
    }
    /// sqrt(self² + other²).
    fn hypot(self, other: Self) -> Self {
        let (a, b) = (self.re(), other.re());
        let h = Real::hypot(a, b);
        let (da, db) = if h > 0.0 { (a / h, b / h) } else { (0.0, 0.0) };
        Self::lin(h, [(self, da), (other, db)])
    }
    /// The larger by value (self on a tie, as f64::max with equal arguments).
    fn max(self, other: Self) -> Self {
        if other > self {
            other
        } else {
            self
        }
    }
    fn min(self, other: Self) -> Self {
        if other < self {
            other
        } else {
            self
        }
    }
    /// Clamped to [lo, hi] by value (a constant outside).
    fn clamp(self, lo: f64, hi: f64) -> Self {
        if self < lo {
            Self::cst(lo)
        } else if self > hi {
            Self::cst(hi)
        } else {
            self
        }
    }
    fn is_finite(self) -> bool;
}

impl Real for f64 {
    fn re(self) -> f64 {
        self
    }
    fn cst(v: f64) -> Self {
        v
    }
    fn chain(self, value: f64, _: f64) -> Self {
        value
    }
    fn lin<const J: usize>(value: f64, _: [(Self, f64); J]) -> Self {
        value
    }
    fn chain_with(self, value: f64, _: impl FnOnce() -> f64) -> Self {
        value
    }
    fn lin_with<const J: usize>(value: f64, _: [Self; J], _: impl FnOnce() -> [f64; J]) -> Self {
        value
    }
    // The elementary functions are the libm crate's (pure Rust), not the platform's C library:
    // the Windows DLL would otherwise take exp, log, pow, cos, tanh and hypot from the
    // msvcrt.dll of the machine it runs on, and its results would differ from Linux's (glibc's)
    // in the last bits, which a stiff, switching model amplifies. With these, the linux64 and
    // win64 binaries compute the same bits (tests/win64/run.sh compares them).
    fn exp(self) -> Self {
        libm::exp(self)
    }
    fn exp_m1(self) -> Self {
        libm::expm1(self)
    }
    fn ln(self) -> Self {
        libm::log(self)
    }
    fn ln_1p(self) -> Self {
        libm::log1p(self)
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn tanh(self) -> Self {
        libm::tanh(self)
    }
    fn sin(self) -> Self {
        libm::sin(self)
    }
    fn cos(self) -> Self {
        libm::cos(self)
    }
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
    fn powf(self, n: f64) -> Self {
        libm::pow(self, n)
    }
    fn recip(self) -> Self {
        f64::recip(self)
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
    fn signum(self) -> Self {
        f64::signum(self)
    }
    fn copysign(self, sign: f64) -> Self {
        f64::copysign(self, sign)
    }
    fn hypot(self, other: Self) -> Self {
        libm::hypot(self, other)
    }
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    fn min(self, other: Self) -> Self {
        f64::min(self, other)
    }
    fn clamp(self, lo: f64, hi: f64) -> Self {
        f64::clamp(self, lo, hi)
    }
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

/// A value with `K` directional derivatives (forward mode).
#[derive(Clone, Copy, Debug)]
pub struct Dual<const K: usize> {
    pub re: f64,
    pub eps: [f64; K],
}

impl<const K: usize> Dual<K> {
    /// The value `re` moving along lane `lane` with unit speed.
    pub fn seed(re: f64, lane: usize) -> Self {
        let mut eps = [0.0; K];
        eps[lane] = 1.0;
        Dual { re, eps }
    }
    /// The value `re` moving with derivatives `eps`.
    pub fn new(re: f64, eps: [f64; K]) -> Self {
        Dual { re, eps }
    }
}

impl<const K: usize> PartialEq for Dual<K> {
    fn eq(&self, o: &Self) -> bool {
        self.re == o.re
    }
}
impl<const K: usize> PartialOrd for Dual<K> {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        self.re.partial_cmp(&o.re)
    }
}
impl<const K: usize> PartialEq<f64> for Dual<K> {
    fn eq(&self, o: &f64) -> bool {
        self.re == *o
    }
}
impl<const K: usize> PartialOrd<f64> for Dual<K> {
    fn partial_cmp(&self, o: &f64) -> Option<std::cmp::Ordering> {
        self.re.partial_cmp(o)
    }
}

impl<const K: usize> Add for Dual<K> {
    type Output = Self;
    fn add(mut self, o: Self) -> Self {
        self.re += o.re;
        for (a, b) in self.eps.iter_mut().zip(o.eps) {
            *a += b;
        }
        self
    }
}
impl<const K: usize> Sub for Dual<K> {
    type Output = Self;
    fn sub(mut self, o: Self) -> Self {
        self.re -= o.re;
        for (a, b) in self.eps.iter_mut().zip(o.eps) {
            *a -= b;
        }
        self
    }
}
impl<const K: usize> Mul for Dual<K> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let mut eps = [0.0; K];
        for (k, e) in eps.iter_mut().enumerate() {
            *e = self.eps[k] * o.re + self.re * o.eps[k];
        }
        Dual {
            re: self.re * o.re,
            eps,
        }
    }
}
impl<const K: usize> Div for Dual<K> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let q = self.re / o.re;
        let mut eps = [0.0; K];
        for (k, e) in eps.iter_mut().enumerate() {
            *e = (self.eps[k] - q * o.eps[k]) / o.re;
        }
        Dual { re: q, eps }
    }
}
impl<const K: usize> Neg for Dual<K> {
    type Output = Self;
    fn neg(self) -> Self {
        Dual {
            re: -self.re,
            eps: self.eps.map(|e| -e),
        }
    }
}
impl<const K: usize> Add<f64> for Dual<K> {
    type Output = Self;
    fn add(mut self, o: f64) -> Self {
        self.re += o;
        self
    }
}
impl<const K: usize> Sub<f64> for Dual<K> {
    type Output = Self;
    fn sub(mut self, o: f64) -> Self {
        self.re -= o;
        self
    }
}
impl<const K: usize> Mul<f64> for Dual<K> {
    type Output = Self;
    fn mul(self, o: f64) -> Self {
        Dual {
            re: self.re * o,
            eps: self.eps.map(|e| e * o),
        }
    }
}
impl<const K: usize> Div<f64> for Dual<K> {
    type Output = Self;
    fn div(self, o: f64) -> Self {
        Dual {
            re: self.re / o,
            eps: self.eps.map(|e| e / o),
        }
    }
}
impl<const K: usize> AddAssign for Dual<K> {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<const K: usize> SubAssign for Dual<K> {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl<const K: usize> MulAssign<f64> for Dual<K> {
    fn mul_assign(&mut self, o: f64) {
        *self = *self * o;
    }
}

impl<const K: usize> Real for Dual<K> {
    fn re(self) -> f64 {
        self.re
    }
    fn cst(v: f64) -> Self {
        Dual {
            re: v,
            eps: [0.0; K],
        }
    }
    fn chain(self, value: f64, slope: f64) -> Self {
        Dual {
            re: value,
            eps: self.eps.map(|e| e * slope),
        }
    }
    fn lin<const J: usize>(value: f64, parts: [(Self, f64); J]) -> Self {
        let mut eps = [0.0; K];
        for (arg, d) in parts {
            for (e, a) in eps.iter_mut().zip(arg.eps) {
                *e += d * a;
            }
        }
        Dual { re: value, eps }
    }
    fn chain_with(self, value: f64, slope: impl FnOnce() -> f64) -> Self {
        self.chain(value, slope())
    }
    fn lin_with<const J: usize>(
        value: f64,
        args: [Self; J],
        parts: impl FnOnce() -> [f64; J],
    ) -> Self {
        let d = parts();
        let mut eps = [0.0; K];
        for (arg, d) in args.iter().zip(d) {
            for (e, a) in eps.iter_mut().zip(arg.eps) {
                *e += d * a;
            }
        }
        Dual { re: value, eps }
    }
    fn is_finite(self) -> bool {
        self.re.is_finite() && self.eps.iter().all(|e| e.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A function using every operation, generic so it runs on f64 and on duals.
    fn f<T: Real>(x: T, y: T) -> T {
        let a = (x * y + x / y - y * 2.0 + 1.0).exp() / 3.0;
        let b = (x * x + 1.0).ln() + (x * 0.1).exp_m1() + (y * 0.5).ln_1p();
        let c = (x * x + y).sqrt() * (x - y).tanh() + x.sin() * y.cos();
        let d = x.powi(3) - y.powf(1.5) + x.recip() + (x - y * 3.0).abs();
        let e = x.hypot(y) + x.copysign(-1.0) + x.max(y) - x.min(y) + (x * 3.0).clamp(-1.0, 5.0);
        -(a + b + c + d + e)
    }

    #[test]
    fn derivatives_match_central_differences_and_values_match_f64() {
        for (x, y) in [(0.7, 1.3), (1.9, 0.4), (-0.6, 2.2)] {
            let d = f(Dual::<2>::seed(x, 0), Dual::seed(y, 1));
            assert_eq!(d.re, f(x, y), "the value is the f64 evaluation's");
            let h = 1e-6;
            let dx = (f(x + h, y) - f(x - h, y)) / (2.0 * h);
            let dy = (f(x, y + h) - f(x, y - h)) / (2.0 * h);
            for (got, fd) in [(d.eps[0], dx), (d.eps[1], dy)] {
                assert!((got - fd).abs() < 1e-7 * fd.abs().max(1.0), "{got} vs {fd}");
            }
        }
    }

    #[test]
    fn known_partials_enter_through_chain_and_lin() {
        let (x, y) = (Dual::<2>::seed(2.0, 0), Dual::seed(3.0, 1));
        let g = Dual::lin(6.0, [(x, 3.0), (y, 2.0)]); // x·y at (2, 3)
        assert_eq!((g.re, g.eps), (6.0, [3.0, 2.0]));
        let h = (x * y).chain(36.0, 12.0); // (x y)² at (2, 3)
        assert_eq!(h.eps, [36.0, 24.0]);
        assert_eq!((x * y).chain_with(36.0, || 12.0).eps, h.eps);
        assert_eq!(Dual::lin_with(6.0, [x, y], || [3.0, 2.0]).eps, g.eps);
        assert_eq!(f64::lin_with(6.0, [2.0, 3.0], || unreachable!()), 6.0);
        // Comparisons and max look at values only.
        assert!(x < y && x < 2.5 && x == 2.0);
        assert_eq!(x.max(y).eps, [0.0, 1.0]);
        assert_eq!((x * 10.0).clamp(0.0, 1.0).eps, [0.0, 0.0]);
    }
}
