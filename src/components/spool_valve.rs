//! Four-edge spool valve (seed 000 §2.2, Fig. 2.5; eq. 2.2a, 2.2d).
//!
//! Edges P→A and B→T open for x_v > 0, P→B and A→T for x_v < 0. Each has its own lap: a
//! positive overlap o keeps the edge closed over |x_v| < o, a negative one is an underlap
//! (seed 000's u = −o). The A-side edges have width w_A, the B side w_B (a single-rod valve
//! matches w_A/w_B to A_A/A_B, seed 000 §2.5).

use super::orifice::{Orifice, OrificeLaw};
use crate::ad::Real;
use fmu_derive::Variables;

#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct SpoolValve {
    /// Area gradient of P→A and A→T \[m\].
    #[variable(
        vr = 12,
        name = "valve.w_A",
        unit = "m",
        start = 0.012,
        min = 0.0,
        exclusive_min,
        max = 10.0,
        description = "area gradient (port width) of the A-side edges P->A and A->T"
    )]
    pub w_a: f64,
    /// Area gradient of P→B and B→T \[m\].
    #[variable(
        vr = 13,
        name = "valve.w_B",
        unit = "m",
        start = 0.008,
        min = 0.0,
        exclusive_min,
        max = 10.0,
        description = "area gradient (port width) of the B-side edges P->B and B->T"
    )]
    pub w_b: f64,
    /// Overlaps of P→A, A→T, P→B, B→T \[m\] (negative = underlap).
    #[variable(vr = 14, name = "valve.overlap_PA", unit = "m", start = 0.0, min = -0.1, max = 0.1,
        description = "lap of edge P->A: positive = overlap (closed for x_v below it), negative = underlap")]
    pub overlap_pa: f64,
    #[variable(vr = 15, name = "valve.overlap_AT", unit = "m", start = 0.0, min = -0.1, max = 0.1,
        description = "lap of edge A->T (opens for x_v < -overlap_AT); positive = overlap, negative = underlap")]
    pub overlap_at: f64,
    #[variable(vr = 16, name = "valve.overlap_PB", unit = "m", start = 0.0, min = -0.1, max = 0.1,
        description = "lap of edge P->B (opens for x_v < -overlap_PB); positive = overlap, negative = underlap")]
    pub overlap_pb: f64,
    #[variable(vr = 17, name = "valve.overlap_BT", unit = "m", start = 0.0, min = -0.1, max = 0.1,
        description = "lap of edge B->T (opens for x_v > overlap_BT); positive = overlap, negative = underlap")]
    pub overlap_bt: f64,
    /// Radial clearance c_r \[m\].
    #[variable(
        vr = 18,
        name = "valve.c_r",
        unit = "m",
        start = 3e-6,
        min = 0.0,
        max = 1e-3,
        description = "radial spool-bush clearance; leakage area w*c_r at a closed edge (seed 000 eq. 2.2a)"
    )]
    pub c_r: f64,
    #[nested]
    pub orifice: Orifice,
}

/// Valve flows [m³/s]: into chamber A and into chamber B.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PortFlows<T = f64> {
    pub q_a: T,
    pub q_b: T,
    /// Flow drawn from port P [m³/s].
    pub q_p: T,
}

impl SpoolValve {
    /// Flow area \[m²\] and hydraulic diameter \[m\] of an edge of width `w` opened by `s`
    /// (s = x − lap, negative when closed): A = w sqrt(max(s,0)² + c_r²) (eq. 2.2a) — a closed
    /// edge keeps the clearance gap w·c_r (C6); d_h = 4A / perimeter of the w × h slot.
    pub fn edge<T: Real>(&self, w_m: f64, opening_m: T) -> (T, T) {
        let s = opening_m.max(T::cst(0.0));
        let h = (s * s + self.c_r * self.c_r).sqrt();
        (h * w_m, h * w_m * 2.0 / (h + w_m))
    }

    fn edge_flow<T: Real>(&self, law: &OrificeLaw, w_m: f64, opening_m: T, dp_pa: T) -> T {
        let (area, d_h) = self.edge(w_m, opening_m);
        law.flow(area, d_h, dp_pa)
    }

    /// Flows into A and B for spool position `x_v` \[m\] and the port pressures \[Pa\]. Each edge
    /// sees its own upstream and downstream pressure (pitfall 3 of seed-models.md).
    pub fn flows<T: Real>(&self, x_v: T, p_s: T, p_t: T, p_a: T, p_b: T) -> PortFlows<T> {
        let law = self.orifice.law();
        let q_pa = self.edge_flow(&law, self.w_a, x_v - self.overlap_pa, p_s - p_a);
        let q_at = self.edge_flow(&law, self.w_a, -x_v - self.overlap_at, p_a - p_t);
        let q_pb = self.edge_flow(&law, self.w_b, -x_v - self.overlap_pb, p_s - p_b);
        let q_bt = self.edge_flow(&law, self.w_b, x_v - self.overlap_bt, p_b - p_t);
        PortFlows {
            q_a: q_pa - q_at,
            q_b: q_pb - q_bt,
            q_p: q_pa + q_pb,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn valve(c_r: f64, lap: f64) -> SpoolValve {
        SpoolValve {
            w_a: 0.012,
            w_b: 0.008,
            overlap_pa: lap,
            overlap_at: lap,
            overlap_pb: lap,
            overlap_bt: lap,
            c_r,
            // λ_crit tiny: fully turbulent, so the seed's constant-C_d law can be checked exactly.
            orifice: Orifice {
                cd: 0.6,
                lambda_crit: 1e-9,
                rho: 870.0,
                nu: 4.6e-5,
            },
        }
    }

    #[test]
    fn c5_orifice_law_and_direction_logic() {
        let v = valve(0.0, 0.0);
        let (ps, pt, pa, pb) = (21e6, 1e5, 8e6, 5e6);
        let k = 0.6 * (2.0 / 870.0f64).sqrt();
        for x in [1e-4, 5e-4, 1e-3] {
            let f = v.flows(x, ps, pt, pa, pb);
            // x > 0: P→A with Δp = p_S − p_A into A, B→T with Δp = p_B − p_T out of B.
            assert!((f.q_a / (k * 0.012 * x * (ps - pa).sqrt()) - 1.0).abs() < 1e-6);
            assert!((f.q_b / (-k * 0.008 * x * (pb - pt).sqrt()) - 1.0).abs() < 1e-6);
            let r = v.flows(-x, ps, pt, pa, pb);
            // x < 0: A→T out of A, P→B into B.
            assert!((r.q_a / (-k * 0.012 * x * (pa - pt).sqrt()) - 1.0).abs() < 1e-6);
            assert!((r.q_b / (k * 0.008 * x * (ps - pb).sqrt()) - 1.0).abs() < 1e-6);
        }
        // Flow ∝ opening.
        let (f1, f2) = (v.flows(2e-4, ps, pt, pa, pb), v.flows(4e-4, ps, pt, pa, pb));
        assert!((f2.q_a / f1.q_a - 2.0).abs() < 1e-9);
    }

    #[test]
    fn c6_area_with_lap_and_radial_clearance() {
        let c_r = 5e-6;
        let v = valve(c_r, 0.0);
        let w = 0.012;
        // At the edge-aligned position the area is w·c_r, not 0.
        assert!((v.edge(w, 0.0).0 - w * c_r).abs() < 1e-18);
        // Far from the edge A → w·|x + u|.
        let s = 1e-3;
        assert!((v.edge(w, s).0 / (w * s) - 1.0).abs() < 2e-5);
        assert!((v.edge(w, 3e-5).0 - w * (3e-5f64.powi(2) + c_r * c_r).sqrt()).abs() < 1e-18);
        // Overlap o: only the clearance leaks until |x| > o, then the main flow starts.
        let o = 1e-4;
        let lapped = valve(c_r, o);
        let (ps, pt, pa, pb) = (21e6, 1e5, 1e6, 1e6);
        let leak = lapped.flows(0.0, ps, pt, pa, pb).q_a;
        let inside = lapped.flows(0.9 * o, ps, pt, pa, pb).q_a;
        let beyond = lapped.flows(2.0 * o, ps, pt, pa, pb).q_a;
        // Inside the overlap P→A and A→T both leak through w·c_r: the net is the bridge leak.
        assert!((inside - leak).abs() < 1e-15 * leak.abs().max(1.0));
        assert!(beyond > 10.0 * leak.abs());
        // Underlap (negative overlap): both edges open at x = 0; at the bridge pressure
        // (p_S + p_T)/2 their flows cancel (turbulent, equal areas).
        let under = valve(0.0, -1e-4);
        let bridge = 0.5 * (ps + pt);
        let q0 = under.flows(0.0, ps, pt, bridge, bridge);
        let q_edge = under.orifice.flow(w * 1e-4, 2e-4, ps - bridge);
        assert!(
            q_edge > 1e-4 && q0.q_a.abs() < 1e-12 * q_edge,
            "{q0:?} vs {q_edge}"
        );
    }
}
