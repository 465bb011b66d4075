//! Datasheet parameterisation of the ideal (critical-centre) servovalve: what a catalogue
//! gives ↔ the geometry the servo model consumes ([`SpoolValve`] w_A, w_B, c_r and
//! [`SpoolDynamics`] ω, ζ, x_max).
//!
//! Catalogue conventions (Moog 771/772/773 series catalogue: rated flow at 35 bar per land,
//! i.e. ΔP_N = 70 bar valve drop, and Q = Q_N √(ΔP/ΔP_N); Moog's valve-selection notes size
//! a valve by the frequency of its 90° phase lag; datasheets give the −3 dB amplitude
//! frequency beside it):
//! - rated flow Q_N: the load flow into A at rated current (u = 1, spool at x_max) with the
//!   rated valve drop ΔP_N shared by the two metering lands in series, i.e. ΔP_N/2 per land
//!   (the B side passes w_B/w_A of it);
//! - null leakage: the total P→T flow with the spool centred, ports A and B blocked, at the
//!   supply pressure given (the bridge settles at (p_S + p_T)/2, both clearance edges of each
//!   side in series);
//! - the spool as a second-order lag: its phase is −90° at ω_n exactly, and its amplitude
//!   ratio is 1/√2 at r = f_−3dB/f_−90° with r² = 1 − 2ζ² + √((1 − 2ζ²)² + 1);
//! - rated current i_N: u = i / i_N.
//!
//! Inverting the flow figures uses the model's own edge law ([`SpoolValve::flows`], with its
//! laminar transition and clearance), so datasheet → geometry → datasheet is exact.

use super::{bisect, Ports};
use crate::components::orifice::Orifice;
use crate::components::spool_dynamics::SpoolDynamics;
use crate::components::spool_valve::SpoolValve;
use fmu_derive::Variables;

/// What a servovalve datasheet gives.
#[derive(Clone, Copy, Debug, PartialEq, Variables)]
pub struct Datasheet {
    /// Rated flow Q_N through the A side at rated current [m³/s].
    #[variable(
        vr = 140,
        name = "valve.Q_nom",
        unit = "m3/s",
        start = 6.33333333333333e-4,
        min = 0.0,
        exclusive_min,
        max = 1.0,
        description = "datasheet: rated flow Q_N into A at full command with the rated drop valve.dp_nom shared by the two lands; Q = Q_N sqrt(dp/dp_nom)"
    )]
    pub q_nom: f64,
    /// Rated valve drop ΔP_N over both lands (70 bar in the Moog catalogues) \[Pa\].
    #[variable(
        vr = 141,
        name = "valve.dp_nom",
        unit = "Pa",
        start = 70e5,
        min = 0.0,
        exclusive_min,
        max = 1e9,
        description = "datasheet: rated valve drop over both lands (70 bar in the Moog catalogues)"
    )]
    pub dp_nom: f64,
    /// Null leakage P→T with A, B blocked at supply `p_leak` [m³/s].
    #[variable(
        vr = 142,
        name = "valve.Q_leak",
        unit = "m3/s",
        start = 2.5e-5,
        min = 0.0,
        max = 1.0,
        description = "datasheet: null leakage P->T with the spool centred and A, B blocked, at supply valve.p_leak"
    )]
    pub q_leak: f64,
    /// Supply pressure of the leakage figure (tank at 0) \[Pa\].
    #[variable(
        vr = 143,
        name = "valve.p_leak",
        unit = "Pa",
        start = 210e5,
        min = 0.0,
        exclusive_min,
        max = 1e9,
        description = "datasheet: supply pressure of the null-leakage figure (tank at 0)"
    )]
    pub p_leak: f64,
    /// Frequency of −90° phase of spool position over command \[Hz\].
    #[variable(
        vr = 144,
        name = "valve.f_90",
        unit = "Hz",
        start = 80.0,
        min = 0.0,
        exclusive_min,
        max = 1e5,
        description = "datasheet: frequency of -90 deg phase of spool position over command (= the spool's natural frequency)"
    )]
    pub f_90: f64,
    /// Frequency where the amplitude ratio falls to −3 dB \[Hz\].
    #[variable(
        vr = 145,
        name = "valve.f_3dB",
        unit = "Hz",
        start = 82.0,
        min = 0.0,
        exclusive_min,
        max = 1e5,
        description = "datasheet: frequency where the spool's amplitude ratio falls to -3 dB (sets the damping ratio; 0 < f_3dB/f_90 < 1.554)"
    )]
    pub f_3db: f64,
    /// Rated current \[A\]: u = i / i_N.
    #[internal]
    pub i_rated: f64,
}

impl Default for Datasheet {
    /// A 38 L/min valve at 70 bar (a size of the Moog 772 series: 10, 19 or 38 L/min at 35 bar
    /// per land); the rest chosen here: leakage 1.5 L/min at 210 bar (2.4 % of the full flow
    /// there, inside seed 000's "2 to 3 %"), −90° at 80 Hz and −3 dB at 82 Hz (ζ = 0.69, about
    /// the servo model's default spool ω = 500 rad/s = 79.6 Hz, ζ = 0.7), rated current 15 mA.
    fn default() -> Self {
        Datasheet {
            q_nom: Self::Q_NOM_START,
            dp_nom: Self::DP_NOM_START,
            q_leak: Self::Q_LEAK_START,
            p_leak: Self::P_LEAK_START,
            f_90: Self::F_90_START,
            f_3db: Self::F_3DB_START,
            i_rated: 15e-3,
        }
    }
}

/// The geometry a datasheet leaves open: the spool stroke, the B/A width ratio (a single-rod
/// cylinder wants A_B/A_A, seed 000 §2.5) and the fluid/edge constants.
#[derive(Clone, Copy, Debug)]
pub struct Design {
    /// Stroke at rated current \[m\].
    pub x_max: f64,
    /// w_B / w_A \[1\].
    pub width_ratio: f64,
    pub orifice: Orifice,
}

/// Damping ratio ζ \[1\] of a second-order lag whose amplitude is −3 dB at `r` = f_−3dB/f_−90°;
/// None outside 0 < r < √(1 + √2) (no positive ζ reaches it).
pub fn zeta_from_ratio(r: f64) -> Option<f64> {
    let s = r * r;
    let num = 2.0 - (1.0 - s) * (1.0 - s);
    (r > 0.0 && num > 0.0).then(|| (num / (4.0 * s)).sqrt())
}

/// f_−3dB / f_−90° \[1\] of a second-order lag with damping ratio `zeta`.
pub fn ratio_from_zeta(zeta: f64) -> f64 {
    let a = 1.0 - 2.0 * zeta * zeta;
    (a + (a * a + 1.0).sqrt()).sqrt()
}

/// Load flow into A at full stroke and ΔP_N/2 per land [m³/s]: the metered P→A flow less the
/// clearance leak of the closed A→T edge, as a flow test bench measures it.
fn rated_flow(v: &SpoolValve, x_max: f64, dp_nom: f64) -> f64 {
    let ports = Ports {
        p_s: dp_nom,
        p_t: 0.0,
        p_a: 0.5 * dp_nom,
        p_b: 0.5 * dp_nom,
    };
    super::main_stage_flows(v, x_max, &ports).q_a
}

/// Centred-spool P→T flow with A, B blocked at supply `p_s` (tank 0) [m³/s]; the bridge sits
/// at p_S/2 on both sides (each side's two edges are equal).
fn null_leakage(v: &SpoolValve, p_s: f64) -> f64 {
    let bridge = 0.5 * p_s;
    let ports = Ports {
        p_s,
        p_t: 0.0,
        p_a: bridge,
        p_b: bridge,
    };
    super::main_stage_flows(v, 0.0, &ports).q_p
}

impl Datasheet {
    /// The valve and spool for `design`; Err names the figure that cannot be met.
    pub fn to_geometry(&self, d: &Design) -> Result<(SpoolValve, SpoolDynamics), String> {
        let zeta = zeta_from_ratio(self.f_3db / self.f_90).ok_or_else(|| {
            format!(
                "f_3dB / f_90 = {} is outside (0, 1.554): no second-order spool has it",
                self.f_3db / self.f_90
            )
        })?;
        let mut v = SpoolValve {
            w_a: 0.0,
            w_b: 0.0,
            overlap_pa: 0.0,
            overlap_at: 0.0,
            overlap_pb: 0.0,
            overlap_bt: 0.0,
            c_r: 0.0,
            orifice: d.orifice,
        };
        // w and c_r interact only weakly (c_r ≪ x_max): alternate until both are fixed.
        for _ in 0..50 {
            let (w_old, c_old) = (v.w_a, v.c_r);
            v.w_a = bisect(1e-9, 10.0, |w| {
                rated_flow(&SpoolValve { w_a: w, ..v }, d.x_max, self.dp_nom) - self.q_nom
            })
            .ok_or("Q_N is out of reach of a port width up to 10 m")?;
            v.w_b = d.width_ratio * v.w_a;
            v.c_r = bisect(0.0, d.x_max, |c| {
                null_leakage(&SpoolValve { c_r: c, ..v }, self.p_leak) - self.q_leak
            })
            .ok_or("the null leakage needs a clearance beyond the stroke")?;
            if v.w_a == w_old && v.c_r == c_old {
                break;
            }
        }
        let spool = SpoolDynamics {
            omega: 2.0 * std::f64::consts::PI * self.f_90,
            zeta,
            x_max: d.x_max,
        };
        Ok((v, spool))
    }

    /// The datasheet figures of a valve: rated flow at the valve drop `dp_nom` \[Pa\], leakage
    /// at supply `p_leak` \[Pa\], current scale `i_rated` \[A\].
    pub fn from_geometry(
        v: &SpoolValve,
        s: &SpoolDynamics,
        dp_nom: f64,
        p_leak: f64,
        i_rated: f64,
    ) -> Self {
        let f_90 = s.omega / (2.0 * std::f64::consts::PI);
        Datasheet {
            q_nom: rated_flow(v, s.x_max, dp_nom),
            dp_nom,
            q_leak: null_leakage(v, p_leak),
            p_leak,
            f_90,
            f_3db: ratio_from_zeta(s.zeta) * f_90,
            i_rated,
        }
    }

    /// Normalised command \[1\] for a coil current `i` \[A\].
    pub fn command(&self, i: f64) -> f64 {
        i / self.i_rated
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn second_order_bandwidth_figures_invert() {
        for zeta in [0.3, 0.5, 0.7, 1.0, 1.5] {
            let r = ratio_from_zeta(zeta);
            assert!((zeta_from_ratio(r).unwrap() / zeta - 1.0).abs() < 1e-12);
            // |H(j r ω_n)| = 1/√2 by construction.
            let s = r * r;
            let mag = 1.0 / ((1.0 - s).powi(2) + (2.0 * zeta * r).powi(2)).sqrt();
            assert!((mag - 0.5f64.sqrt()).abs() < 1e-12);
        }
        assert!(zeta_from_ratio(1.6).is_none() && zeta_from_ratio(0.0).is_none());
    }
}
