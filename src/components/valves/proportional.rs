//! Spool valves with a position-controlled spool: the ideal servovalve (the servo model's
//! valve today) and the proportional valve with its deadband.
//!
//! Seed 000 §2.3: "in a proportional valve the deadband is about 10 to 15 % of the maximum
//! possible actuation command", and both classes close an LVDT loop on the spool, so the
//! spool follows the command and the deadband is the overlap of the four metering edges
//! (pitfall 37 of seed-models.md: on the command → spool → edge path, not on the flow). A
//! servovalve has a negligible deadband: `deadband = 0` is the critical-centre valve.
//!
//! Seed 000 proposes no compensation; amplifier cards of proportional valves offer a
//! "deadband jump" (the command is shifted past the overlap): with `u_eps > 0` the spool
//! reference is sign(u)·(d + (1 − d)|u|)·x_max, made continuous through a small linear band
//! |u| < u_ε around zero so a closed loop does not chatter on the jump.

use super::{main_stage_flows, Ports, ValveDynamics, ValveModel};
use crate::ad::Real;
use crate::components::spool_dynamics::{SpoolDynamics, SpoolMode};
use crate::components::spool_valve::{PortFlows, SpoolValve};
use fmu_derive::Variables;

/// A four-edge main stage behind a second-order position-controlled spool.
#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct ProportionalValve {
    /// Edge geometry; its four overlaps are set from `deadband` by [`Self::new`].
    #[internal]
    pub stage: SpoolValve,
    #[internal]
    pub spool: SpoolDynamics,
    /// Deadband as a fraction of the full command \[1\] (seed 000: 0.10–0.15; 0 = servovalve).
    #[variable(
        vr = 146,
        name = "valve.proportional.deadband",
        unit = "1",
        start = 0.12,
        min = 0.0,
        max = 0.99,
        description = "proportional: deadband as a fraction of the full command (seed 000 section 2.3: 10 to 15 %); all four edges overlap by deadband * valve.x_max"
    )]
    pub deadband: f64,
    /// Half-width u_ε of the continuous band of the deadband jump \[1\]; 0 = no compensation.
    #[variable(
        vr = 147,
        name = "valve.proportional.u_eps",
        unit = "1",
        start = 0.0,
        min = 0.0,
        max = 1.0,
        description = "proportional: half-width of the linear band of the deadband jump (the command is shifted past the overlap beyond it); 0 = no compensation"
    )]
    pub u_eps: f64,
    #[internal]
    pub mode: SpoolMode,
}

impl ProportionalValve {
    /// The valve with all four edges overlapped by deadband·x_max, and the deadband jump with
    /// the band half-width `compensation` if given.
    pub fn new(
        stage: SpoolValve,
        spool: SpoolDynamics,
        deadband: f64,
        compensation: Option<f64>,
    ) -> Self {
        let o = deadband * spool.x_max;
        ProportionalValve {
            stage: SpoolValve {
                overlap_pa: o,
                overlap_at: o,
                overlap_pb: o,
                overlap_bt: o,
                ..stage
            },
            spool,
            deadband,
            u_eps: compensation.unwrap_or(0.0),
            mode: SpoolMode::Free,
        }
    }

    /// Spool reference \[m\] for the command `u` \[1\], after the optional deadband jump.
    pub fn reference<T: Real>(&self, u: T) -> T {
        let u = u.clamp(-1.0, 1.0);
        let shaped = match (self.u_eps > 0.0).then_some(self.u_eps) {
            None => u,
            Some(eps) => {
                if u.abs() >= eps {
                    self.jump(u.abs()).copysign(u.re())
                } else {
                    // The line through 0 that meets the jump at ±u_ε.
                    u * self.jump(eps) / eps
                }
            }
        };
        self.spool.reference(shaped)
    }

    /// The compensated command d + (1 − d)·a \[1\] for a command magnitude `a` \[1\].
    fn jump<T: Real>(&self, a: T) -> T {
        a * (1.0 - self.deadband) + self.deadband
    }
}

/// Free, the spool is the second-order lag on the reference; on a stop it rests.
impl ValveDynamics<2> for ProportionalValve {
    fn rhs<T: Real>(&self, u: T, _: &Ports<T>, x: &[T; 2], dx: &mut [T; 2]) {
        *dx = match self.mode {
            SpoolMode::Free => [x[1], self.spool.acceleration(self.reference(u), x[0], x[1])],
            SpoolMode::AtMax | SpoolMode::AtMin => [T::cst(0.0); 2],
        };
    }
    fn flows<T: Real>(&self, x: &[T; 2], ports: &Ports<T>) -> PortFlows<T> {
        main_stage_flows(&self.stage, x[0], ports)
    }
}

/// States: spool position x_v \[m\], spool velocity [m/s].
impl ValveModel<2> for ProportionalValve {
    type Mode = SpoolMode;
    fn mode(&self) -> SpoolMode {
        self.mode
    }
    fn rest(&self, _: &Ports) -> [f64; 2] {
        [0.0; 2]
    }
    fn scale(&self) -> [f64; 2] {
        [self.spool.x_max, self.spool.x_max * self.spool.omega]
    }
    fn events(&self, _: f64, u: f64, _: &Ports, x: &[f64; 2], g: &mut dyn FnMut(f64)) {
        self.spool
            .events(self.mode, x[0], self.reference(u), &mut |v| g(v));
    }
    fn settle(&mut self, _: f64, u: f64, _: &Ports, x: &mut [f64; 2]) -> bool {
        let before = self.mode;
        let [mut xv, mut vv] = *x;
        self.mode = self
            .spool
            .settle(self.mode, &mut xv, &mut vv, self.reference(u));
        *x = [xv, vv];
        self.mode != before
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::orifice::Orifice;
    use crate::components::valves::ad_check::check_jacobian;

    fn valve(deadband: f64, compensation: Option<f64>) -> ProportionalValve {
        with_clearance(deadband, compensation, 0.0)
    }

    /// The valve with radial clearance `c_r` \[m\] at its edges.
    fn with_clearance(deadband: f64, compensation: Option<f64>, c_r: f64) -> ProportionalValve {
        let stage = SpoolValve {
            w_a: 0.012,
            w_b: 0.012,
            overlap_pa: 0.0,
            overlap_at: 0.0,
            overlap_pb: 0.0,
            overlap_bt: 0.0,
            c_r,
            orifice: Orifice {
                cd: 0.61,
                lambda_crit: 100.0,
                rho: 870.0,
                nu: 4.6e-5,
            },
        };
        let spool = SpoolDynamics {
            omega: 500.0,
            zeta: 0.7,
            x_max: 1e-3,
        };
        ProportionalValve::new(stage, spool, deadband, compensation)
    }

    #[test]
    fn deadband_jump_is_continuous_and_skips_the_overlap() {
        let v = valve(0.12, Some(0.01));
        let (o, x_max) = (0.12e-3, 1e-3);
        // Beyond u_ε the opening past the overlap is (1 − d)|u|·x_max.
        for u in [0.01, 0.3, 0.8, 1.0] {
            let open = v.reference(u) - o;
            assert!((open - 0.88 * u * x_max).abs() < 1e-15, "u {u}: {open}");
            assert_eq!(v.reference(-u), -v.reference(u));
        }
        // Continuous at ±u_ε, zero at zero.
        assert!((v.reference(0.01 - 1e-12) - v.reference(0.01)).abs() < 1e-12);
        assert_eq!(v.reference(0.0), 0.0);
        // Without compensation the spool follows the command.
        assert_eq!(valve(0.12, None).reference(0.5), 0.5e-3);
    }

    #[test]
    fn dual_jacobian_matches_central_differences() {
        // Smooth pieces (no point within a step of a kink): the differences' truncation and
        // rounding set the bound, 1e-6 of the row's largest entry.
        const TOL: f64 = 1e-6;
        let (x_max, lap) = (1e-3, 0.12e-3);
        let ports = |p_a, p_b| Ports {
            p_s: 21e6,
            p_t: 1e5,
            p_a,
            p_b,
        };
        let mut v = with_clearance(0.12, Some(0.01), 3e-6);
        let scale = v.scale();
        let check = |v: &ProportionalValve, label, u, p, x| {
            check_jacobian::<_, 2, 7>(v, label, u, p, x, scale, TOL);
        };
        check(&v, "free mid-stroke", 0.4, ports(8e6, 6e6), [0.5e-3, 0.1]);
        // 1 µm past the lap, in the linear band of the jump: the laminar leak-to-flow region.
        let x = [lap + 1e-6, -0.02];
        check(&v, "at an edge", 0.004, ports(8e6, 6e6), x);
        // Overrunning load: p_A above supply, p_B below tank, both open edges flow backwards.
        check(&v, "reversed", -0.6, ports(23e6, 0.5e5), [0.3e-3, -0.2]);
        v.mode = SpoolMode::AtMax;
        check(&v, "on the stop", 0.9, ports(8e6, 6e6), [x_max, 0.0]);
        let uncompensated = with_clearance(0.12, None, 3e-6);
        check(
            &uncompensated,
            "no jump",
            -0.3,
            ports(5e6, 9e6),
            [-0.4e-3, 0.3],
        );
    }
}
