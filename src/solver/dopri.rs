//! Dormand–Prince 5(4) (Dormand & Prince, J. Comput. Appl. Math. 6 (1980) 19–26; Hairer,
//! Nørsett & Wanner, Solving ODEs I, II.5): the explicit method the integrator takes where the
//! problem is not stiff at the step its accuracy allows. Seven stages, the seventh at the new
//! state (first same as last: it is the next step's f0 and the step end's evaluation), an
//! embedded order-4 solution for the error, and the stiffness estimate h·|λ| of DOPRI5 from
//! the last two stages, both at t + h.

use super::HybridSystem;
use crate::ad::Real;

/// Stage times c_i.
const C: [f64; 6] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0];
/// Stage weights a_ij of stages 2–6 (row i − 1), lower triangular.
const A: [[f64; 5]; 6] = [
    [0.0; 5],
    [0.2, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
    ],
];
/// Weights of the order-5 solution (b_2 = 0; also the seventh stage's argument).
const B: [f64; 6] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];
/// b − b̂: the error estimate's weights of stages 1–6, and of stage 7.
const E: [f64; 6] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
];
const E7: f64 = -1.0 / 40.0;

/// The work of a step before its seventh stage: the derivatives of stages 2–6 and the
/// argument of stage 6 (for the stiffness estimate).
#[derive(Clone, Debug)]
pub struct Stages<const N: usize> {
    k: [[f64; N]; 5],
    x6: [f64; N],
}

impl<const N: usize> Stages<N> {
    pub fn new() -> Self {
        Stages {
            k: [[0.0; N]; 5],
            x6: [0.0; N],
        }
    }
}

/// Stages 2–6 of a step of size h from (t, x) with f0 = f(t, x), over the active states
/// `idx` (the others stay x); writes the order-5 solution into `xn`. Returns the number of
/// right-hand sides evaluated. The seventh stage is f(t + h, xn), which the caller evaluates
/// (it is also the step end's evaluation) and hands to [`error_and_stiffness`].
#[allow(clippy::too_many_arguments)]
pub fn stages<S: HybridSystem<N>, const N: usize>(
    sys: &S,
    t: f64,
    x: &[f64; N],
    f0: &[f64; N],
    h: f64,
    idx: &[usize],
    st: &mut Stages<N>,
    xn: &mut [f64; N],
) -> u64 {
    let mut xs = *x;
    for s in 1..6 {
        for &i in idx {
            let mut v = A[s][0] * f0[i];
            for (a, k) in A[s][1..s].iter().zip(&st.k) {
                v += a * k[i];
            }
            xs[i] = x[i] + h * v;
        }
        sys.rhs(t + C[s] * h, &xs, &mut st.k[s - 1]);
    }
    st.x6 = xs;
    *xn = *x;
    for &i in idx {
        let mut v = B[0] * f0[i];
        for (b, k) in B[2..].iter().zip(&st.k[1..]) {
            v += b * k[i];
        }
        xn[i] = x[i] + h * v;
    }
    5
}

/// The scaled error norm of a step (weights rtol·(scale + max(|x|, |xn|)), as the
/// Rosenbrock's), the DOPRI5 stiffness estimate h·‖k₇ − k₆‖/‖xn − x₆‖ in the same weights
/// (≈ h·|λ| of the dominant eigenvalue; the explicit method is stable up to about 3.3), from
/// the stages and the seventh stage k7 = f(t + h, xn), and the step's lag
/// ‖xn − x − h f0‖/‖h f0‖: the share of the initial slope's increment the step did not take.
/// On y' = λy the lag is |R(z) − 1 − z|/|z| with z = hλ: |z|/2 for small z, 0.86 at z = −3 and
/// 1 at the stability boundary, where R returns to 1 (R(−3.3) ≈ 0.99) and the step leaves the
/// state where it is. It is 0 where h·f0 is below the tolerance (nothing to lag behind).
#[allow(clippy::too_many_arguments)]
pub fn error_and_stiffness<const N: usize>(
    x: &[f64; N],
    xn: &[f64; N],
    f0: &[f64; N],
    st: &Stages<N>,
    k7: &[f64; N],
    h: f64,
    idx: &[usize],
    scale: &[f64; N],
    rtol: f64,
) -> (f64, f64, f64) {
    let (mut err, mut num, mut den, mut slope, mut missed) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &i in idx {
        let mut e = E[0] * f0[i] + E7 * k7[i];
        for (w, k) in E[2..].iter().zip(&st.k[1..]) {
            e += w * k[i];
        }
        // One weight for the error and the ratios (which any weight leaves ratios of norms):
        // one division per state.
        let inv_w = (scale[i] + x[i].abs().max(xn[i].abs())).recip();
        err += (h * e * inv_w).powi(2);
        num += ((k7[i] - st.k[4][i]) * inv_w).powi(2);
        den += ((xn[i] - st.x6[i]) * inv_w).powi(2);
        slope += (h * f0[i] * inv_w).powi(2);
        missed += ((xn[i] - x[i] - h * f0[i]) * inv_w).powi(2);
    }
    let n = idx.len().max(1) as f64;
    let err = (err / n).sqrt() / rtol;
    let stiffness = if den > 0.0 {
        h * (num / den).sqrt()
    } else {
        0.0
    };
    let lag = if slope >= n * rtol * rtol {
        (missed / slope).sqrt()
    } else {
        0.0
    };
    (err, stiffness, lag)
}

/// The step-size ratio that brings an order-4 error estimate `err` to 0.9⁵ of the
/// tolerance: 0.9 err^(−1/5).
pub fn size_factor(err: f64) -> f64 {
    0.9 * inv_fifth_root(err)
}

/// x^(−1/5) for x > 0 to a few ulp: a first guess from the exponent bits, then four Newton
/// steps on y⁻⁵ = x, each of which squares the relative error (libm's pow took 3 % of an
/// explicit run).
fn inv_fifth_root(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return Real::powf(x, -0.2);
    }
    // log2 y = −(log2 x)/5 on the bits, which are ≈ 2^52 (log2 + 1023 − 0.045).
    const MAGIC: u64 = (6.0 / 5.0 * 4_503_599_627_370_496.0 * (1023.0 - 0.045_046_5)) as u64;
    let mut y = f64::from_bits(MAGIC - x.to_bits() / 5);
    let fifth = x / 5.0;
    for _ in 0..4 {
        let y2 = y * y;
        y *= 1.2 - fifth * (y2 * y2) * y;
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y' = λy.
    struct Linear(f64);

    impl HybridSystem<1> for Linear {
        fn rhs(&self, _t: f64, x: &[f64; 1], dx: &mut [f64; 1]) {
            dx[0] = self.0 * x[0];
        }
        fn events(&self, _t: f64, _x: &[f64; 1], _g: &mut dyn FnMut(f64)) {}
        type Switch = String;
        fn settle(&mut self, _t: f64, _x: &mut [f64; 1]) -> Option<String> {
            None
        }
        fn admissible(&self, _x: &[f64; 1]) -> bool {
            true
        }
        fn scale(&self) -> [f64; 1] {
            [1.0]
        }
    }

    /// One step of y' = λy from y = 1 is the stability polynomial R(z) = Σ z^k/k! (k ≤ 5) +
    /// z⁶/600, and the step's lag |R(z) − 1 − z|/|z|: ≈ |z|/2 for small z, through 0.9 at
    /// z ≈ −3.1, 1 at the boundary z ≈ −3.3 where R returns to 1; the DOPRI5 estimate is |z|.
    #[test]
    fn the_lag_of_a_step_on_the_linear_equation_reaches_one_at_the_stability_boundary() {
        let lambda = -1e3;
        let rtol = 1e-6;
        let mut lags = Vec::new();
        for z in [-0.01, -1.0, -2.0, -3.0, -3.1, -3.15, -3.3] {
            let sys = Linear(lambda);
            let (x, h, mut xn, mut st) = ([1.0], z / lambda, [0.0], Stages::new());
            let f0 = [lambda];
            stages(&sys, 0.0, &x, &f0, h, &[0], &mut st, &mut xn);
            let mut k7 = [0.0];
            sys.rhs(h, &xn, &mut k7);
            let r = 1.0
                + z * (1.0
                    + z * (0.5
                        + z * (1.0 / 6.0 + z * (1.0 / 24.0 + z * (1.0 / 120.0 + z / 600.0)))));
            assert!((xn[0] - r).abs() < 1e-14, "z = {z}: {} vs R = {r}", xn[0]);
            let (_, stiffness, lag) =
                error_and_stiffness(&x, &xn, &f0, &st, &k7, h, &[0], &[1.0], rtol);
            assert!(
                (lag - (r - 1.0 - z).abs() / z.abs()).abs() < 1e-12,
                "z = {z}: lag {lag}"
            );
            assert!(
                (stiffness / z.abs() - 1.0).abs() < 1e-9,
                "z = {z}: estimate {stiffness}"
            );
            lags.push(lag);
        }
        assert!((lags[0] - 0.005).abs() < 1e-4, "{lags:?}");
        assert!(lags[3] < 0.9 && lags[5] > 0.9 && lags[6] > 0.99, "{lags:?}");
        // A step whose initial slope is below the tolerance has no lag to speak of.
        let sys = Linear(lambda);
        let (x, h, mut xn, mut st) = ([1e-12], 3.3 / -lambda, [0.0], Stages::new());
        let f0 = [lambda * x[0]];
        stages(&sys, 0.0, &x, &f0, h, &[0], &mut st, &mut xn);
        let k7 = [lambda * xn[0]];
        assert_eq!(
            error_and_stiffness(&x, &xn, &f0, &st, &k7, h, &[0], &[1.0], rtol).2,
            0.0
        );
    }

    #[test]
    fn the_inverse_fifth_root_is_pows_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for k in -3_000..=3_000 {
            let x = 10f64.powf(k as f64 / 500.0);
            worst = worst.max((inv_fifth_root(x) / x.powf(-0.2) - 1.0).abs());
        }
        assert!(worst < 1e-15, "{worst}");
        assert_eq!(inv_fifth_root(0.0), f64::INFINITY);
        assert!(inv_fifth_root(f64::NAN).is_nan());
    }
}
