//! Cylinder chamber: pressure build-up (seed 000 eq. 2.1b,c) in a liquid carrying free air,
//! which gives the physical cavitation floor.
//!
//! Per unit reference volume the mixture occupies ϑ(p) = (1 − ε) e^{−(p − p0)/β} + ε p0/p
//! (liquid of bulk modulus β plus an isothermal air fraction ε at p0). The effective bulk
//! modulus β_e = −ϑ / (dϑ/dp) equals β for ε = 0; below sqrt(ε p0 β) it falls as p²/(ε p0), and
//! as p → 0 it tends to p, so a chamber being emptied approaches 0 Pa (absolute) without ever
//! reaching it: the void fills with air.

use crate::ad::Real;
use fmu_derive::Variables;

/// Reference pressure p0 of the air fraction: atmosphere \[Pa\].
pub const P_AIR_REF_PA: f64 = 1e5;

#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct Fluid {
    /// Bulk modulus of the air-free liquid β \[Pa\].
    #[variable(
        vr = 38,
        name = "fluid.beta",
        unit = "Pa",
        start = 1e9,
        min = 1e6,
        max = 1e12,
        description = "bulk modulus of the air-free liquid (1 MPa ... 1 TPa)"
    )]
    pub beta: f64,
    /// Free-air volume fraction ε at `P_AIR_REF_PA` \[1\].
    #[variable(
        vr = 41,
        name = "fluid.air_fraction",
        unit = "1",
        start = 1e-5,
        min = 0.0,
        exclusive_min,
        max = 0.5,
        description = "free-air volume fraction at 1e5 Pa; sets the cavitation floor (pressures fall towards 0 Pa, never below)"
    )]
    pub air_fraction: f64,
    /// Density ρ \[kg/m³\] and kinematic viscosity ν [m²/s]: the chambers do not use them; the
    /// model hands them to every metering edge.
    #[variable(
        vr = 39,
        name = "fluid.rho",
        unit = "kg/m3",
        start = 870.0,
        min = 100.0,
        max = 2e4,
        description = "density (100 ... 20000 kg/m3: the range of liquids)"
    )]
    pub rho: f64,
    #[variable(
        vr = 40,
        name = "fluid.nu",
        unit = "m2/s",
        start = 4.6e-5,
        min = 1e-8,
        max = 1.0,
        description = "kinematic viscosity (sets the laminar-turbulent transition of the edges)"
    )]
    pub nu: f64,
}

impl Fluid {
    /// Effective bulk modulus β_e(p) \[Pa\] of the liquid–air mixture at absolute pressure p.
    pub fn effective_bulk_modulus<T: Real>(&self, p_pa: T) -> T {
        // Guards trial states of the integrator; accepted states always have p > 0.
        let p = p_pa.max(T::cst(1e-6));
        let liquid = Real::exp(-(p - P_AIR_REF_PA) / self.beta) * (1.0 - self.air_fraction);
        let air = T::cst(self.air_fraction * P_AIR_REF_PA) / p;
        (liquid + air) / (liquid / self.beta + air / p)
    }

    /// dp/dt [Pa/s] of a chamber of volume `v_m3` receiving the net flow `q_net` [m³/s]
    /// (valve inflow minus the volume swept by the piston minus leakage out, eq. 2.1b,c).
    pub fn pressure_rate<T: Real>(&self, p_pa: T, v_m3: f64, q_net_m3s: T) -> T {
        self.effective_bulk_modulus(p_pa) * q_net_m3s / v_m3
    }

    /// ln(1 − ε), the liquid's share of the reference volume in log form \[1\]: a series for
    /// the small fractions of practice (its first omitted term is below 1e-20 of the sum),
    /// saving a logarithm in every pressure evaluation.
    fn ln_liquid(&self) -> f64 {
        let eps = self.air_fraction;
        if eps <= 1e-4 {
            -eps * (1.0 + eps * (0.5 + eps * (1.0 / 3.0 + 0.25 * eps)))
        } else {
            Real::ln_1p(-eps)
        }
    }

    /// ϑ(p) − 1, with ϑ the specific volume of the mixture relative to its volume at p0 \[1\].
    /// Formed with expm1 so that the small air part keeps its digits next to the liquid's 1.
    fn volume_excess(&self, p_pa: f64) -> f64 {
        let eps = self.air_fraction;
        Real::exp_m1(self.ln_liquid() - (p_pa - P_AIR_REF_PA) / self.beta)
            + eps * P_AIR_REF_PA / p_pa
    }

    /// The chamber state the integrator carries: s = ln ϑ(p) \[1\]. Its rate is the mass
    /// balance ds/dt = −q_net / V — eq. 2.1b,c divided by β_e — so the stiff, strongly
    /// nonlinear β_e(p) leaves the differential equation: near the cavitation floor s moves
    /// like −ln p and a step resolves relative, not absolute, pressure changes.
    pub fn log_volume(&self, p_pa: f64) -> f64 {
        Real::ln_1p(self.volume_excess(p_pa))
    }

    /// The knee of p(s): the log volume s_k \[1\] at p_k = sqrt(ε p0 β) \[Pa\], where the air's
    /// compliance ε p0/p² equals the liquid's 1/β (both [1/Pa], from the ϑ(p) of this module's
    /// head: no seed gives the knee), and the knee's width p_k/β in s \[1\].
    /// Within a few widths of s_k the effective bulk modulus goes from ~p to β: on the time
    /// scale of a step (a chamber's s moves by ~1 per second) p(s) turns there like a hinge,
    /// at cavitation onset and collapse. None without air, where p(s) has no knee.
    pub fn knee(&self) -> Option<(f64, f64)> {
        (self.air_fraction > 0.0).then(|| {
            let p_k = (self.air_fraction * P_AIR_REF_PA * self.beta).sqrt();
            (self.log_volume(p_k), p_k / self.beta)
        })
    }

    /// ds/dt [1/s] of a chamber of volume `v_m3` receiving the net flow `q_net` [m³/s].
    pub fn log_volume_rate<T: Real>(v_m3: T, q_net_m3s: T) -> T {
        -q_net_m3s / v_m3
    }

    /// The pressure \[Pa\] of state s: the root of ϑ(p) = e^s. Its derivative is that of the
    /// implicit function, dp/ds = ϑ/ϑ'(p) = −β_e(p), not that of the Newton iterations; at
    /// the root the liquid's part of ϑ is e^s − ε p0/p, so β_e needs no further exponential.
    pub fn pressure<T: Real>(&self, s: T) -> T {
        self.pressure_at_root(s, self.root(s.re()))
    }

    /// [`Self::pressure`] from the root (p, e^{−s}) of ϑ(p) = e^s that [`Self::root`] gave for
    /// the value of s: a caller that sees the same s again need not solve again.
    pub fn pressure_at_root<T: Real>(&self, s: T, (p, e_ms): (f64, f64)) -> T {
        s.chain_with(p, || {
            let (e_s, air) = (e_ms.recip(), self.air_fraction * P_AIR_REF_PA / p);
            -e_s / ((e_s - air) / self.beta + air / p)
        })
    }

    /// The root of ϑ(p) = e^s \[Pa\], and e^{−s}. With a = ε p0 e^{−s}, the root is
    /// p = p_l + δ, p_l the liquid's own root and δ = −β ln(1 − a/p) the air's correction.
    /// Where that correction is small beside p (the loaded chamber) δ comes from a series in
    /// closed form, with one division and no transcendental function beyond e^{−s}; far below
    /// β (the chamber at tank pressure, the cavitating one) `solve_pressure_low`;
    /// elsewhere, and should that not converge, the bracketed Newton on ln p.
    pub fn root(&self, s: f64) -> (f64, f64) {
        let (p0, beta) = (P_AIR_REF_PA, self.beta);
        let ln_liquid = self.ln_liquid();
        let e_ms = exp_small(-s);
        let p_liq = p0 + beta * (ln_liquid - s); // (1 − ε) e^{−(p_l − p0)/β} = e^s
        let a = self.air_fraction * p0 * e_ms;
        if p_liq > 0.0 {
            let inv = p_liq.recip();
            let z0 = a * inv;
            // ρ = β z₀/p_l, the slope of the correction. With d = δ/p_l and z = a/p =
            // z₀/(1 + d), δ = −β ln(1 − z) reads d (1 + d) = ρ (1 + z/2 + z²/3 + …), and for
            // z₀ ≤ 1e-6, ρ ≤ 1e-4 the right side is ρ' = ρ (1 + z₀ (1 − ρ)/2) to below 1e-16
            // of p: d = ρ' − ρ'² + 2ρ'³ − 5ρ'⁴ (the Catalan series of the quadratic's root, its
            // first omitted term 14ρ'⁵ below 2e-19). One division on the path, no iteration.
            let rho = beta * z0 * inv;
            if z0 <= 1e-6 && rho <= 1e-4 {
                let r = rho + rho * (0.5 * z0) * (1.0 - rho);
                let r2 = r * r;
                let d = r - r2 + r2 * r * (2.0 - 5.0 * r);
                return (p_liq + p_liq * d, e_ms);
            }
        }
        if let Some(p) = self.solve_pressure_low(s, e_ms, ln_liquid) {
            return (p, e_ms);
        }
        let target = Real::exp_m1(s); // ϑ − 1
        (self.solve_pressure_bracketed(s, target, ln_liquid), e_ms)
    }

    /// The root of ϑ(p) = e^s \[Pa\] where it lies far below β (p < 1e-2 β): the cavitating
    /// chamber and the transition to it. Dividing ϑ = e^s by the liquid's volume at p = 0
    /// gives p (c + 1 − e^{−p/β}) = K, c = e^{−p_l/β} − 1 (p_l the liquid's own root, < 0 once
    /// the liquid alone cannot fill the volume) and K = ε p0 (1 + c) e^{−s}: Newton on p with
    /// the series of 1 − e^{−w}, w = p/β, from the root of its quadratic truncation; c from
    /// its series too where |p_l| ≤ 1e-2 β (an expm1 beyond). None when the root is not in
    /// that range.
    fn solve_pressure_low(&self, s: f64, e_ms: f64, ln_liquid: f64) -> Option<f64> {
        let (p0, inv_beta) = (P_AIR_REF_PA, self.beta.recip());
        let u = (s - ln_liquid) - p0 * inv_beta; // −p_l/β
        let c = if u.abs() <= 1e-2 {
            // e^u − 1 = u (1 + u/2 (1 + u/3 (1 + … (1 + u/8)))): the first omitted term,
            // u⁹/9!, is below 3e-22 of the sum.
            u * nested_series(u)
        } else {
            Real::exp_m1(u)
        };
        let k = self.air_fraction * p0 * (1.0 + c) * e_ms;
        // p c + p²/β = K, each root in the form free of cancellation.
        let root = (c * c + 4.0 * k * inv_beta).sqrt();
        let mut p = if c >= 0.0 {
            2.0 * k / (c + root)
        } else {
            0.5 * self.beta * (root - c)
        };
        const W_MAX: f64 = 1e-2; // the series' first omitted term is w⁹/9! < 3e-22·w
        for _ in 0..8 {
            if !(p > 0.0 && p < W_MAX * self.beta) {
                return None;
            }
            let w = p * inv_beta;
            let psi = w * nested_series(-w); // 1 − e^{−w} = −(e^{−w} − 1)
            let g = c + psi;
            let step = (p * g - k) / (g + w * (1.0 - psi));
            p -= step;
            // H(p) = p g − K is convex with p H''/(2 H') ≤ 1: after a step below 1e-8·p
            // what remains is below 1e-16·p.
            if step.abs() <= 1e-8 * p {
                return Some(p);
            }
        }
        None
    }

    /// The root of ϑ(p) = e^s \[Pa\] by Newton on ln p kept inside a bracket (ϑ decreases
    /// monotonically from +∞ at p → 0): robust down to the cavitation floor.
    fn solve_pressure_bracketed(&self, s: f64, target: f64, ln_liquid: f64) -> f64 {
        let (eps, p0, beta) = (self.air_fraction, P_AIR_REF_PA, self.beta);
        let liquid_max = Real::exp_m1(ln_liquid + p0 / beta); // ϑ_liquid − 1 at p = 0
        let air = eps * p0;
        // Bracket [lo, hi] in q = ln p with F(lo) > 0 > F(hi), F(q) = ϑ(e^q) − e^s.
        let (mut lo, mut hi, mut q);
        if target < liquid_max {
            let p_liq = p0 + beta * (ln_liquid - s); // the liquid alone: ln ϑ_l(p) = s
            let r = 2.0 * air / (p_liq * (1.0 + target));
            let p_hi = if r < 1.0 {
                p_liq - beta * Real::ln_1p(-r)
            } else {
                p_liq + beta
            };
            (lo, hi) = (Real::ln(p_liq), Real::ln(p_hi));
            // First-order correction for the air: ϑ_l falls by (1 + ϑ−1) δ/β as p rises by δ.
            let p_start = p_liq + air * beta / (p_liq * (1.0 + target));
            q = Real::ln(p_start).clamp(lo, hi);
        } else {
            let p_gas = air / (target - liquid_max); // the air against the incompressible limit
            (lo, hi) = (Real::ln(air / (1.0 + target)), Real::ln(p_gas));
            q = hi;
        }
        for _ in 0..60 {
            let p = Real::exp(q);
            let l_m1 = Real::exp_m1(ln_liquid - (p - p0) / beta);
            let f = l_m1 + air / p - target;
            if f > 0.0 {
                lo = q;
            } else {
                hi = q;
            }
            let df = -(1.0 + l_m1) * p / beta - air / p;
            let step = f / df;
            // Newton converges quadratically with |F''/F'| = O(1) in ln p: after a step below
            // 1e-8 the remaining error is ~1e-16, within the last digits of p.
            if step.abs() <= 1e-8 {
                return Real::exp(q - step);
            }
            let mut next = q - step;
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            q = next;
        }
        Real::exp(q)
    }
}

/// e^x, by its Taylor polynomial of degree 10 where |x| ≤ 1/8 (the first omitted term,
/// x¹¹/11!, is below 3e-18 of the sum): the log volumes of a liquid-filled chamber, |s| ≤ 0.1
/// up to 100 MPa, need no call into libm.
fn exp_small(x: f64) -> f64 {
    if x.abs() > 0.125 {
        return Real::exp(x);
    }
    const INV_FACT: [f64; 11] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40_320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
    ];
    // Estrin's scheme: the terms pair up independently, so the chain of dependent
    // multiply-adds is 5 long instead of Horner's 10 (this sits on the path of every rhs).
    let c = &INV_FACT;
    let (x2, pair) = (x * x, |k: usize| c[k] + c[k + 1] * x);
    let (x4, q0, q1, q2) = (
        x2 * x2,
        pair(0) + pair(2) * x2,
        pair(4) + pair(6) * x2,
        pair(8) + c[10] * x2,
    );
    (q0 + q1 * x4) + q2 * (x4 * x4)
}

/// 1 + u/2 (1 + u/3 (1 + … (1 + u/n))), so that u times it is e^u − 1, with as many terms
/// as |u| ≤ 1e-2 needs for the first omitted one, u^n/(n+1)!, to stay below 2e-17 of the sum:
/// n = 4 up to |u| = 2e-4, 6 up to 6e-3, 8 beyond (a cavitating chamber's w = p/β is far below
/// 2e-4, and its s mostly too).
fn nested_series(u: f64) -> f64 {
    const INV: [f64; 7] = [
        1.0 / 8.0,
        1.0 / 7.0,
        1.0 / 6.0,
        1.0 / 5.0,
        0.25,
        1.0 / 3.0,
        0.5,
    ];
    let a = u.abs();
    let from = if a <= 2e-4 {
        4
    } else if a <= 6e-3 {
        2
    } else {
        0
    };
    INV[from..]
        .iter()
        .fold(1.0, |t, &inv_n| 1.0 + u * inv_n * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_knee_is_where_the_mixture_is_half_as_stiff_as_the_liquid() {
        for (beta, eps) in [(1e9, 1e-7), (1.6e9, 1e-3), (2e8, 1e-9)] {
            let fluid = Fluid {
                beta,
                air_fraction: eps,
                rho: Fluid::RHO_START,
                nu: Fluid::NU_START,
            };
            let (s_k, width) = fluid.knee().expect("air has a knee");
            let p_k = fluid.pressure(s_k);
            assert!(
                (p_k / (eps * P_AIR_REF_PA * beta).sqrt() - 1.0).abs() < 1e-12,
                "{p_k}"
            );
            assert!((width - p_k / beta).abs() <= 1e-12 * width);
            // β_e = 1/(1/β + ε p0/p²) to first order in the air: β/2 at p_k.
            let ratio = fluid.effective_bulk_modulus(p_k) / beta;
            assert!((ratio - 0.5).abs() < 1e-3, "{ratio}");
            // A few widths either side the chamber is gas-soft or liquid-stiff.
            let soft = fluid.effective_bulk_modulus(fluid.pressure(s_k + 10.0 * width)) / beta;
            let stiff = fluid.effective_bulk_modulus(fluid.pressure(s_k - 10.0 * width)) / beta;
            assert!(soft < 0.02 && stiff > 0.95, "{soft} {stiff}");
        }
        let liquid = Fluid {
            rho: Fluid::RHO_START,
            nu: Fluid::NU_START,
            beta: 1e9,
            air_fraction: 0.0,
        };
        assert!(liquid.knee().is_none());
    }

    #[test]
    fn the_small_exponential_is_libms_to_an_ulp() {
        let mut worst: f64 = 0.0;
        for k in -20_000..=20_000 {
            let x = 0.13 * k as f64 / 20_000.0;
            worst = worst.max((exp_small(x) / x.exp() - 1.0).abs());
        }
        assert!(worst <= 2.0 * f64::EPSILON, "{worst}");
    }

    #[test]
    fn c1_blocked_piston_compressibility() {
        // dP/dt = β Q / V (eq. 2.1b with ẏ = 0), exact as the air fraction vanishes.
        let f = Fluid {
            rho: Fluid::RHO_START,
            nu: Fluid::NU_START,
            beta: 1.4e9,
            air_fraction: 1e-12,
        };
        let (v, q, p) = (2e-4 + 3e-3 * 0.1, 1e-4, 10e6);
        let rate = f.pressure_rate(p, v, q);
        assert!((rate / (1.4e9 * q / v) - 1.0).abs() < 1e-9, "{rate}");
    }

    #[test]
    fn log_volume_state_round_trips_and_carries_the_same_dynamics() {
        for eps in [1e-12, 1e-7, 1e-5, 1e-2] {
            let f = Fluid {
                rho: Fluid::RHO_START,
                nu: Fluid::NU_START,
                beta: 1e9,
                air_fraction: eps,
            };
            for p in [1e-6, 1e-2, 1.0, 3e2, 1e4, 1e5, 2e6, 2e7, 9e7] {
                let back = f.pressure(f.log_volume(p));
                assert!((back / p - 1.0).abs() < 1e-9, "eps {eps} p {p}: {back}");
                // ds/dt = −q/V ⇔ dp/dt = β_e q / V: dp/ds = −β_e.
                let be = f.effective_bulk_modulus(p);
                let ds = 1e-7 * p / be; // moves p by 1e-7 of itself
                let s0 = f.log_volume(p);
                let dpds = (f.pressure(s0 + ds) - f.pressure(s0 - ds)) / (2.0 * ds);
                assert!(
                    (-dpds / be - 1.0).abs() < 1e-4,
                    "eps {eps} p {p}: {dpds} vs {be}"
                );
                // The dual number carries the implicit derivative: the same slope, exactly.
                let d = f.pressure(crate::ad::Dual::<1>::seed(s0, 0));
                assert_eq!(d.re, f.pressure(s0));
                let slope = -f.effective_bulk_modulus(d.re);
                assert!((d.eps[0] / slope - 1.0).abs() < 1e-12, "eps {eps} p {p}");
                assert!((d.eps[0] / dpds - 1.0).abs() < 1e-4, "eps {eps} p {p}");
            }
        }
    }

    #[test]
    fn the_liquid_newton_agrees_with_the_bracketed_solve() {
        for eps in [1e-12, 1e-7, 1e-5, 1e-3] {
            let f = Fluid {
                rho: Fluid::RHO_START,
                nu: Fluid::NU_START,
                beta: 1e9,
                air_fraction: eps,
            };
            // A log sweep 1e-6 … 4e8 Pa, across the fast paths' entry conditions.
            for k in 0..=200 {
                let p = 1e-6 * (4e14f64).powf(k as f64 / 200.0);
                let s = f.log_volume(p);
                let bracketed = f.solve_pressure_bracketed(s, s.exp_m1(), f.ln_liquid());
                let (fast, _) = f.root(s);
                // What rounding s to f64 leaves undetermined: β·ulp(s), plus p's own digits.
                let floor = 4e-15 * p + 2.0 * f.beta * s.abs() * f64::EPSILON;
                assert!(
                    (fast - bracketed).abs() < floor,
                    "eps {eps} p {p}: {fast} vs {bracketed}"
                );
            }
        }
    }

    #[test]
    fn air_softens_the_fluid_only_at_low_pressure_and_gives_a_floor() {
        let f = Fluid {
            rho: Fluid::RHO_START,
            nu: Fluid::NU_START,
            beta: 1e9,
            air_fraction: 1e-5,
        };
        assert!((f.effective_bulk_modulus(20e6) / 1e9 - 1.0).abs() < 1e-3);
        assert!(f.effective_bulk_modulus(1e5) < 0.95e9);
        // Below sqrt(ε p0 β) ≈ 3e4 Pa the air's compressibility takes over: β_e ≈ p²/(ε p0).
        let soft = f.effective_bulk_modulus(1e3);
        assert!((soft / (1e3f64.powi(2) / 1.0) - 1.0).abs() < 0.01, "{soft}");
        // Near vacuum the air fills the chamber and β_e → p: p decays, never crosses 0.
        for p in [1e-4, 1e-6] {
            assert!((f.effective_bulk_modulus(p) / p - 1.0).abs() < 1e-3);
        }
    }
}
