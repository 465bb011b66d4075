//! The assembled pilot-operated proportional valve of seed 002 (Fig. 2): two PWM-driven
//! solenoids move the pilot spool (1, 2) against its springs, friction and flow force (31);
//! the pilot's U-notch edges (29, 30) fill and vent the two control chambers (33); their
//! pressure difference drives the main spool (3, 32) against its preloaded spring (4),
//! friction and flow force; the pilot's holding current plus a PID on the main-spool position
//! set the solenoid current demand, a PI per solenoid sets its PWM duty at every period start.
//!
//! Orientation (flipped from the seed's Fig. 12, pitfall 10, so u > 0 opens P→A as in the
//! rest of the family): solenoid a pushes the pilot to +x_p, which feeds chamber A past the
//! overlap Δ2; chamber A pushes the main spool to +x_m, which opens P→A and B→T past Δm.
//!
//! Where the seed leaves it open (pitfalls 10–13, 17): the pilot force on the main spool is
//! the signed (P_a − P_b)·A_v; the Coulomb frictions and the main spring's preload are smooth
//! (tanh over `v_friction`, `x_preload`) rather than set-valued, so the preload band at
//! x_m = 0 is a stiff spring the implicit integrator handles; the pilot's dynamic flow force
//! is neglected as the seed does, the main stage's dynamic one too (its eq. 37 is
//! dimensionally inconsistent as printed); the main steady flow force is the jet-momentum
//! law of solenoid_valve.rs instead of the measured curve of Fig. 14 (data not in the text).
//!
//! States: λ_a, i_da, λ_b, i_db (drives), x_p, v_p (pilot), P_a, P_b (control chambers),
//! x_m, v_m (main spool), ∫e_x (position PID), ∫e_ia, ∫e_ib (current PIs).

use super::{ControlChambers, PilotPorts, PilotSpring, PwmDrive, PwmSolenoid};
use crate::ad::Real;
use crate::components::chamber::Fluid;
use crate::components::orifice::Orifice;
use crate::components::spool_dynamics::SpoolMode;
use crate::components::spool_valve::{PortFlows, SpoolValve};
use crate::components::valves::solenoid_valve::{steady_flow_force, FlowForce};
use crate::components::valves::{
    main_stage_flows, stop_events, stop_settle, Ports, ValveDynamics, ValveModel,
};
use fmu_derive::Variables;

pub const LAMBDA_A: usize = 0;
pub const ID_A: usize = 1;
pub const LAMBDA_B: usize = 2;
pub const ID_B: usize = 3;
pub const X_P: usize = 4;
pub const V_P: usize = 5;
pub const P_A: usize = 6;
pub const P_B: usize = 7;
pub const X_M: usize = 8;
pub const V_M: usize = 9;
pub const E_X: usize = 10;
pub const E_IA: usize = 11;
pub const E_IB: usize = 12;

/// The pilot stage (1), (2), (25)–(31).
#[derive(Clone, Copy, Debug)]
pub struct PilotSpool {
    /// Spool and armature mass m_p \[kg\].
    pub mass: f64,
    /// Viscous coefficient b_p [N·s/m].
    pub b: f64,
    /// Coulomb friction F_pf \[N\].
    pub f_coulomb: f64,
    pub spring: PilotSpring,
    /// Stroke x_pmax \[m\] (2.0 mm from seed 002's percentages).
    pub x_max: f64,
    pub ports: PilotPorts,
    /// Edges with C_tu = 0.7, λ_crit = 100 (seed 002 eq. 28).
    pub orifice: Orifice,
    /// Hydraulic diameter of an open notch \[m\] (taken as R_u).
    pub d_h: f64,
    /// Flow angle θ_k \[rad\].
    pub jet_angle: f64,
    /// Pilot supply (after the reducing valve), absolute \[Pa\].
    pub p_supply: f64,
}

/// The main stage (3), (4), (32).
#[derive(Clone, Copy, Debug)]
pub struct MainSpool {
    /// Moving mass M \[kg\].
    pub mass: f64,
    /// Viscous coefficient b_m [N·s/m].
    pub b: f64,
    /// Spring rate k_m [N/m] and preload F_mk0 \[N\].
    pub k: f64,
    pub f_preload: f64,
    /// Friction F_mf \[N\].
    pub f_friction: f64,
    /// Stroke x_mmax \[m\].
    pub x_max: f64,
    /// The four main edges (overlap Δm = 0.75 mm, seed 002).
    pub stage: SpoolValve,
    pub flow_force: FlowForce,
}

/// The valve's electronics: the pilot's holding current plus a PID on the main-spool position
/// → current demand, PI per solenoid → PWM duty (seed 002: "gains adjusted based on the real
/// valve", values not given).
#[derive(Clone, Copy, Debug)]
pub struct Control {
    /// [A/m], [A/(m·s)], [A·s/m]
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// Largest current demand \[A\].
    pub i_max: f64,
    /// [1/A], [1/(A·s)]
    pub kp_i: f64,
    pub ki_i: f64,
}

#[derive(Clone, Copy, Debug, Variables)]
#[variable(vr = 171, name = "valve.pilot.f_pwm", unit = "Hz", start = 2000.0, min = 10.0, max = 2e4, targets(drive_a.pwm.f_p, drive_b.pwm.f_p),
    description = "pilot_operated: PWM frequency of the solenoid drives (seed 002: 2 kHz; 10 Hz ... 20 kHz, the range of valve amplifiers; the switching drive at most 5 kHz: each period is two located events)")]
#[variable(vr = 172, name = "valve.pilot.U_s", unit = "V", start = 24.0, min = 0.0, exclusive_min, max = 1e4, targets(drive_a.pwm.u_s, drive_b.pwm.u_s),
    description = "pilot_operated: drive supply voltage")]
#[variable(vr = 5, name = "valve.pilot.drive", enumeration, enum_type = PwmDrive, targets(drive_a.drive, drive_b.drive),
    description = "pilot_operated: the PWM drives switching or averaged over a period")]
#[variable(vr = 173, name = "valve.pilot.p_pilot", unit = "Pa", start = 31e5, min = 0.0, exclusive_min, max = 1e9, targets(pilot.p_supply),
    description = "pilot_operated: pilot supply pressure after the reducing valve (absolute)")]
#[variable(vr = 174, name = "valve.pilot.x_max", unit = "m", start = 3e-3, min = 0.0, exclusive_min, max = 0.1, targets(main.x_max),
    description = "pilot_operated: main-spool stroke; u = 1 demands x_max")]
#[variable(vr = 175, name = "valve.pilot.w", unit = "m", start = 0.02, min = 0.0, exclusive_min, max = 10.0, targets(main.stage.w_a, main.stage.w_b),
    description = "pilot_operated: port width of the main stage's edges")]
#[variable(vr = 176, name = "valve.pilot.overlap", unit = "m", start = 0.75e-3, min = 0.0, max = 0.1, targets(main.stage.overlap_pa, main.stage.overlap_at, main.stage.overlap_pb, main.stage.overlap_bt),
    description = "pilot_operated: overlap of the main stage's four edges (seed 002: 0.75 mm; below valve.pilot.x_max)")]
pub struct PilotOperatedValve {
    /// Solenoid a (pushes +x_p) and b (pushes −x_p).
    pub drive_a: PwmSolenoid,
    pub drive_b: PwmSolenoid,
    pub pilot: PilotSpool,
    #[internal]
    pub chambers: ControlChambers,
    pub main: MainSpool,
    #[internal]
    pub control: Control,
    /// Velocity scale of the smoothed Coulomb frictions [m/s].
    #[internal]
    pub v_friction: f64,
    /// Position scale of the smoothed main-spring preload \[m\].
    #[internal]
    pub x_preload: f64,
    /// Stop modes of the pilot and the main spool.
    #[internal]
    pub mode: (SpoolMode, SpoolMode),
}

impl PilotOperatedValve {
    /// Starts both PWM drives' periods at `t0` \[s\] (see [`PwmSolenoid::start_at`]).
    pub fn start_at(&mut self, t0: f64) -> Result<(), String> {
        self.drive_a.start_at(t0)?;
        self.drive_b.start_at(t0)
    }
    /// Main-spool reference \[m\] for the command u.
    pub fn reference<T: Real>(&self, u: T) -> T {
        u.clamp(-1.0, 1.0) * self.main.x_max
    }

    /// Current \[A\] that holds the pilot at the centre of its dead zone, (Δ1 + Δ2)/2, against
    /// its springs: the static balance of (1) with the chamber ports closed (no flow force) and
    /// the friction left to the PID; solenoid a's fit, the two solenoids being alike.
    pub fn holding_current(&self) -> f64 {
        let pl = &self.pilot;
        let x_c = 0.5 * (pl.ports.delta1 + pl.ports.delta2);
        let coil = &self.drive_a.coil;
        coil.i_l(coil.flux_for_force(pl.spring.force(x_c), x_c), x_c)
    }

    /// Current demands of solenoids a and b \[A\] and the PID's integrator rate \[m\] (held while
    /// the demand saturates outward). The demand is the holding current towards the
    /// reference's side (none at the centre, where the springs centre the pilot) plus the PID,
    /// split by sign. Without the feedforward the integral has to supply the whole holding
    /// current, which takes a fast integral; while the pilot sits in its dead zone the main
    /// spool is locked and the error stays, so that integral winds until the pilot crosses into
    /// P–A or A–T, and the main spool hunts in a slow limit cycle (6 % of its stroke, the pilot
    /// between 41 and 60 % of its). With it the integral only trims the remainder, slowly, and
    /// the hold settles with the pilot at the P–A edge Δ2, admitting chamber A's leakage.
    pub fn current_demand<T: Real>(&self, u: T, x: &[T; 13]) -> (T, T, T) {
        let c = &self.control;
        let x_ref = self.reference(u);
        let e = x_ref - x[X_M];
        let side = if x_ref > 0.0 {
            1.0
        } else if x_ref < 0.0 {
            -1.0
        } else {
            0.0
        };
        let raw = T::cst(side * self.holding_current()) + e * c.kp + x[E_X] * c.ki - x[V_M] * c.kd;
        let i = raw.clamp(-c.i_max, c.i_max);
        let rate = if raw != i && raw * e > 0.0 {
            T::cst(0.0)
        } else {
            e
        };
        let zero = T::cst(0.0);
        (i.max(zero), (-i).max(zero), rate)
    }

    /// Duty of a solenoid's PI for demand `i_dem` and current `i` with integrator `z`, and the
    /// integrator rate (held while the duty saturates).
    fn duty<T: Real>(&self, i_dem: T, i: T, z: T) -> (T, T) {
        let c = &self.control;
        let e = i_dem - i;
        let raw = e * c.kp_i + z * c.ki_i;
        let d = raw.clamp(0.0, 1.0);
        let rate = if raw != d && raw * e > 0.0 {
            T::cst(0.0)
        } else {
            e
        };
        (d, rate)
    }

    /// The control duties \[1\] of drives a and b as they act at state `x`: switching, those
    /// sampled at the last period start; averaged, those the current PIs give now.
    fn acting_duties<T: Real>(&self, u: T, x: &[T; 13]) -> (T, T) {
        if self.drive_a.averaged() {
            let (i_a, i_b) = self.currents(x);
            let (dem_a, dem_b, _) = self.current_demand(u, x);
            (
                self.duty(dem_a, i_a, x[E_IA]).0,
                self.duty(dem_b, i_b, x[E_IB]).0,
            )
        } else {
            (T::cst(self.drive_a.d_c), T::cst(self.drive_b.d_c))
        }
    }
    /// The drives as they act at state `x` (their duties from [`Self::acting_duties`]).
    fn acting_drives(&self, u: f64, x: &[f64; 13]) -> (PwmSolenoid, PwmSolenoid) {
        let (mut a, mut b) = (self.drive_a, self.drive_b);
        (a.d_c, b.d_c) = self.acting_duties(u, x);
        (a, b)
    }
    fn drives<T: Real>(&self, x: &[T; 13]) -> ([T; 2], [T; 2]) {
        ([x[LAMBDA_A], x[ID_A]], [x[LAMBDA_B], x[ID_B]])
    }
    /// The armature travel \[m\] each solenoid's fit reads at pilot position `x_p` \[m\]:
    /// solenoid a pushes +x_p, b −x_p.
    fn armatures<T: Real>(x_p: T) -> (T, T) {
        (x_p, -x_p)
    }

    /// Solenoid currents \[A\].
    pub fn currents<T: Real>(&self, x: &[T; 13]) -> (T, T) {
        let ((a, b), (s_a, s_b)) = (self.drives(x), Self::armatures(x[X_P]));
        (self.drive_a.current(&a, s_a), self.drive_b.current(&b, s_b))
    }

    /// Pilot flows into chambers A and B [m³/s] at pilot position x_p, draining to `p_t` \[Pa\]
    /// (25, 28, 30).
    pub fn pilot_flows<T: Real>(&self, x_p: T, p_a: T, p_b: T, p_t: T) -> (T, T) {
        let pl = &self.pilot;
        let a = pl.ports.areas(x_p);
        let q = |area: T, dp: T| pl.orifice.flow(area, T::cst(pl.d_h), dp);
        let p_s = T::cst(pl.p_supply);
        (
            q(a.pa, p_s - p_a) - q(a.at, p_a - p_t),
            q(a.pb, p_s - p_b) - q(a.bt, p_b - p_t),
        )
    }

    /// Pilot steady flow force \[N\] along +x_p (31): 2 C_q cos θ_k A_k |ΔP_k| per edge, closing
    /// it (P–A and B–T open towards +x_p, A–T and P–B towards −x_p).
    pub fn pilot_flow_force<T: Real>(&self, x_p: T, p_a: T, p_b: T, p_t: T) -> T {
        let pl = &self.pilot;
        let a = pl.ports.areas(x_p);
        let p_s = T::cst(pl.p_supply);
        let k = 2.0 * pl.orifice.cd * Real::cos(pl.jet_angle);
        (-a.pa * (p_s - p_a).abs() + a.at * (p_a - p_t).abs() + a.pb * (p_s - p_b).abs()
            - a.bt * (p_b - p_t).abs())
            * k
    }

    /// Net force on the pilot \[N\] (1).
    fn pilot_force<T: Real>(&self, x: &[T; 13], x_p: T, v_p: T, p_t: T) -> T {
        let ((a, b), (s_a, s_b)) = (self.drives(x), Self::armatures(x_p));
        let pl = &self.pilot;
        let f_m = self.drive_a.coil.force(a[0], s_a) - self.drive_b.coil.force(b[0], s_b);
        f_m - pl.spring.force(x_p)
            - v_p * pl.b
            - Real::tanh(v_p / self.v_friction) * pl.f_coulomb
            - self.pilot_flow_force(x_p, x[P_A], x[P_B], p_t)
    }

    /// Net force on the main spool \[N\] (3), (4), (32).
    fn main_force<T: Real>(&self, x: &[T; 13], x_m: T, v_m: T, p: &Ports<T>) -> T {
        let m = &self.main;
        let f_hy = (x[P_A] - x[P_B]) * self.chambers.a_v;
        let spring = x_m * m.k + Real::tanh(x_m / self.x_preload) * m.f_preload;
        f_hy - spring - v_m * m.b - Real::tanh(v_m / self.v_friction) * m.f_friction
            + steady_flow_force(&m.stage, &m.flow_force, x_m, p)
    }
}

impl Default for PilotOperatedValve {
    /// Seed 002's given figures (Table 1, second half: Δ2, A_v, C_ep, V_a, V_b, β_e, Δm; the
    /// PWM's 26 µs and 2 kHz; C_tu = 0.7, λ_crit = 100) with the rest chosen here and tuned by
    /// hand so the 90 % step lands on the paper's timing (C45–C47): 30 g pilot on 2 × 8 kN/m
    /// springs (one blocked beyond 1 mm), 1.5 N friction, 30 bar pilot supply; a 0.3 kg main
    /// spool on 100 kN/m with a 100 N preload, 20 N friction, 1000 N·s/m damping, ±3 mm stroke,
    /// 20 mm port widths; the holding current (1.33 A) plus a PID of 3000 A/m, 10³ A/(m·s),
    /// 20 A·s/m; current PI 5 /A, 500 /(A·s). Measured (tests/pilot_valve.rs): delay 22.7 ms,
    /// 95 % at 63.6 ms, overshoot 0.2 %; closing 4.6 / 56.5 ms; holding, the pilot at 54 % of
    /// its stroke on average over 0.1–0.25 s, the main spool settling within 0.75 % of its
    /// stroke there and steady after (0.05 % over 2–3 s).
    fn default() -> Self {
        let drive = PwmSolenoid::new(Default::default(), Default::default(), 0.0);
        let oil = Orifice {
            cd: 0.7,
            lambda_crit: 100.0,
            rho: Fluid::RHO_START,
            nu: Fluid::NU_START,
        };
        let delta_m = Self::OVERLAP_START;
        PilotOperatedValve {
            drive_a: drive,
            drive_b: drive,
            pilot: PilotSpool {
                mass: 0.03,
                b: 20.0,
                f_coulomb: 1.5,
                spring: PilotSpring {
                    k_p: 8e3,
                    x0: 1e-3,
                    f_pk0: 8.0,
                },
                x_max: 2.0e-3,
                ports: PilotPorts::default(),
                orifice: oil,
                d_h: 0.5e-3,
                jet_angle: 69f64.to_radians(),
                p_supply: Self::P_PILOT_START,
            },
            chambers: ControlChambers::default(),
            main: MainSpool {
                mass: 0.3,
                b: 1000.0,
                k: 100e3,
                f_preload: 100.0,
                f_friction: 20.0,
                x_max: Self::X_MAX_START,
                stage: SpoolValve {
                    w_a: Self::W_START,
                    w_b: Self::W_START,
                    overlap_pa: delta_m,
                    overlap_at: delta_m,
                    overlap_pb: delta_m,
                    overlap_bt: delta_m,
                    c_r: 5e-6,
                    orifice: oil,
                },
                flow_force: FlowForce {
                    c_vel: 0.98,
                    jet_angle: 69f64.to_radians(),
                    l_pa: 0.0,
                    l_at: 0.0,
                    l_pb: 0.0,
                    l_bt: 0.0,
                },
            },
            control: Control {
                kp: 3000.0,
                ki: 1e3,
                kd: 20.0,
                i_max: 2.2,
                kp_i: 5.0,
                ki_i: 500.0,
            },
            v_friction: 1e-3,
            x_preload: 5e-6,
            mode: (SpoolMode::Free, SpoolMode::Free),
        }
    }
}

impl ValveDynamics<13> for PilotOperatedValve {
    fn rhs<T: Real>(&self, u: T, p: &Ports<T>, x: &[T; 13], dx: &mut [T; 13]) {
        let (a, b) = self.drives(x);
        let zero = T::cst(0.0);
        let (mut da, mut db) = ([zero; 2], [zero; 2]);
        let (d_a, d_b) = self.acting_duties(u, x);
        let (s_a, s_b) = Self::armatures(x[X_P]);
        self.drive_a.rhs_at_duty(d_a, &a, s_a, &mut da);
        self.drive_b.rhs_at_duty(d_b, &b, s_b, &mut db);
        [dx[LAMBDA_A], dx[ID_A]] = da;
        [dx[LAMBDA_B], dx[ID_B]] = db;
        (dx[X_P], dx[V_P]) = match self.mode.0 {
            SpoolMode::Free => (
                x[V_P],
                self.pilot_force(x, x[X_P], x[V_P], p.p_t) / self.pilot.mass,
            ),
            _ => (zero, zero),
        };
        let (q_a, q_b) = self.pilot_flows(x[X_P], x[P_A], x[P_B], p.p_t);
        (dx[P_A], dx[P_B]) = self
            .chambers
            .pressure_rates(q_a, q_b, x[P_A], x[P_B], x[V_M], p.p_t);
        (dx[X_M], dx[V_M]) = match self.mode.1 {
            SpoolMode::Free => (
                x[V_M],
                self.main_force(x, x[X_M], x[V_M], p) / self.main.mass,
            ),
            _ => (zero, zero),
        };
        let (i_a, i_b) = self.currents(x);
        let (dem_a, dem_b, e_rate) = self.current_demand(u, x);
        dx[E_X] = e_rate;
        dx[E_IA] = self.duty(dem_a, i_a, x[E_IA]).1;
        dx[E_IB] = self.duty(dem_b, i_b, x[E_IB]).1;
    }
    fn flows<T: Real>(&self, x: &[T; 13], p: &Ports<T>) -> PortFlows<T> {
        main_stage_flows(&self.main.stage, x[X_M], p)
    }
}

impl ValveModel<13> for PilotOperatedValve {
    type Mode = (SpoolMode, SpoolMode);
    fn mode(&self) -> Self::Mode {
        self.mode
    }
    fn rest(&self, p: &Ports) -> [f64; 13] {
        let mut x = [0.0; 13];
        (x[P_A], x[P_B]) = (p.p_t, p.p_t);
        x
    }
    fn scale(&self) -> [f64; 13] {
        let (xp, xm) = (self.pilot.x_max, self.main.x_max);
        [
            0.1, 0.1, 0.1, 0.1, xp, 0.1, 1e5, 1e5, xm, 0.1, 1e-4, 1e-3, 1e-3,
        ]
    }
    fn events(&self, t: f64, u: f64, p: &Ports, x: &[f64; 13], g: &mut dyn FnMut(f64)) {
        let (a, b) = self.drives(x);
        let (drive_a, drive_b) = self.acting_drives(u, x);
        let (s_a, s_b) = Self::armatures(x[X_P]);
        drive_a.events(t, &a, s_a, g);
        drive_b.events(t, &b, s_b, g);
        stop_events(
            self.mode.0,
            x[X_P],
            self.pilot.x_max,
            |s| self.pilot_force(x, s, 0.0, p.p_t),
            g,
        );
        stop_events(
            self.mode.1,
            x[X_M],
            self.main.x_max,
            |s| self.main_force(x, s, 0.0, p),
            g,
        );
    }
    fn settle(&mut self, t: f64, u: f64, p: &Ports, x: &mut [f64; 13]) -> bool {
        let before = (self.mode, self.drive_a.phase, self.drive_b.phase);
        // Duties are sampled when a PWM period begins (both drives share the clock); averaged,
        // they follow the PIs.
        if self.drive_a.averaged() {
            (self.drive_a, self.drive_b) = self.acting_drives(u, x);
        } else if t >= self.drive_a.t_period + 1.0 / self.drive_a.pwm.f_p - 1e-12 {
            let (i_a, i_b) = self.currents(x);
            let (dem_a, dem_b, _) = self.current_demand(u, x);
            self.drive_a.d_c = self.duty(dem_a, i_a, x[E_IA]).0;
            self.drive_b.d_c = self.duty(dem_b, i_b, x[E_IB]).0;
        }
        let (mut a, mut b) = self.drives(x);
        let (s_a, s_b) = Self::armatures(x[X_P]);
        self.drive_a.settle(t, &mut a, s_a);
        self.drive_b.settle(t, &mut b, s_b);
        [x[LAMBDA_A], x[ID_A]] = a;
        [x[LAMBDA_B], x[ID_B]] = b;
        let me = *self;
        let xs = *x;
        let (mut xp, mut vp) = (x[X_P], x[V_P]);
        self.mode.0 = stop_settle(self.mode.0, &mut xp, &mut vp, me.pilot.x_max, |s| {
            me.pilot_force(&xs, s, 0.0, p.p_t)
        });
        (x[X_P], x[V_P]) = (xp, vp);
        let xs = *x;
        let (mut xm, mut vm) = (x[X_M], x[V_M]);
        self.mode.1 = stop_settle(self.mode.1, &mut xm, &mut vm, me.main.x_max, |s| {
            me.main_force(&xs, s, 0.0, p)
        });
        (x[X_M], x[V_M]) = (xm, vm);
        (self.mode, self.drive_a.phase, self.drive_b.phase) != before
    }
    fn admissible(&self, x: &[f64; 13]) -> bool {
        x.iter().all(|v| v.is_finite()) && x[P_A] > 0.0 && x[P_B] > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::Dual;
    use crate::components::valves::pilot_operated::DrivePhase;

    /// Inputs differentiated: the 13 states, then u and the port pressures p_s, p_t, p_a, p_b.
    const N_IN: usize = 18;
    /// Outputs compared: dx/dt of the 13 states, then q_a, q_b, q_p.
    const N_OUT: usize = 16;

    /// (u \[1\], ports \[Pa\], state) of an input vector laid out as [`N_IN`] says.
    fn unpack<T: Real>(inp: &[T; N_IN]) -> (T, Ports<T>, [T; 13]) {
        let p = Ports {
            p_s: inp[14],
            p_t: inp[15],
            p_a: inp[16],
            p_b: inp[17],
        };
        (inp[13], p, std::array::from_fn(|k| inp[k]))
    }

    /// dx/dt then the port flows, laid out as [`N_OUT`] says.
    fn pack<T: Real>(dx: [T; 13], q: PortFlows<T>) -> [T; N_OUT] {
        let flows = [q.q_a, q.q_b, q.q_p];
        std::array::from_fn(|k| if k < 13 { dx[k] } else { flows[k - 13] })
    }

    /// The outputs on f64, through the member's `ValveModel` methods.
    fn eval_f64(v: &PilotOperatedValve, inp: &[f64; N_IN]) -> [f64; N_OUT] {
        let (u, p, x) = unpack(inp);
        let mut dx = [0.0; 13];
        v.rhs(u, &p, &x, &mut dx);
        pack(dx, v.flows(&x, &p))
    }

    /// The outputs on duals seeded on every input.
    fn eval_dual(v: &PilotOperatedValve, inp: &[f64; N_IN]) -> [Dual<N_IN>; N_OUT] {
        let (u, p, x) = unpack(&std::array::from_fn(|k| Dual::seed(inp[k], k)));
        let mut dx = [Dual::cst(0.0); 13];
        v.rhs(u, &p, &x, &mut dx);
        pack(dx, v.flows(&x, &p))
    }

    /// Sets the integrators so that the position PID asks for `i_raw` \[A\] and the current PIs
    /// of a and b for the duties `d` \[1\], inside their limits: the loops are smooth there.
    fn set_loops(v: &PilotOperatedValve, u: f64, x: &mut [f64; 13], i_raw: f64, d: [f64; 2]) {
        let c = &v.control;
        let x_ref = v.reference(u);
        let feedforward = x_ref.signum() * v.holding_current();
        x[E_X] = (i_raw - feedforward - c.kp * (x_ref - x[X_M]) + c.kd * x[V_M]) / c.ki;
        let (i_a, i_b) = v.currents(x);
        let (dem_a, dem_b, _) = v.current_demand(u, x);
        x[E_IA] = (d[0] - c.kp_i * (dem_a - i_a)) / c.ki_i;
        x[E_IB] = (d[1] - c.kp_i * (dem_b - i_b)) / c.ki_i;
    }

    /// The valve with a solenoid fit whose every coefficient moves with the armature position
    /// (the defaults have none, seed 002's fitted values being lost), so the checks see it.
    fn with_gap_dependent_fit(mut v: PilotOperatedValve) -> PilotOperatedValve {
        let coil = &mut v.drive_a.coil;
        coil.f1 = [5.5, 800.0];
        coil.f3 = [5.0, 500.0, 2e5, 0.0];
        coil.k_s = [0.01, 2.0, 0.0, 0.0, 0.0];
        coil.t_s = [1e-3, 0.1, 0.0, 0.0, 0.0];
        coil.h[0] = [300.0, 2e4, 0.0, 0.0];
        v.drive_b.coil = v.drive_a.coil;
        v
    }

    /// Each solenoid's fit is evaluated where its armature is: a at the pilot position, b at
    /// its mirror (b pushes −x_p).
    #[test]
    fn the_solenoid_currents_follow_the_pilot_position() {
        let v = with_gap_dependent_fit(PilotOperatedValve::default());
        let coil = v.drive_a.coil;
        let mut x = [0.0; 13];
        [x[LAMBDA_A], x[ID_A], x[LAMBDA_B], x[ID_B]] = [0.2, 0.01, 0.05, 0.005];
        x[X_P] = 1.5e-3;
        let (i_a, i_b) = v.currents(&x);
        assert_eq!(i_a, coil.i_l(0.2, 1.5e-3) + 0.01);
        assert_eq!(i_b, coil.i_l(0.05, -1.5e-3) + 0.005);
        // The gap terms move the currents by ~20 % here: a fit read at x_p = 0 would show.
        assert!((i_a / (coil.i_l(0.2, 0.0) + 0.01) - 1.0).abs() > 0.1);
        assert!((i_b / (coil.i_l(0.05, 0.0) + 0.005) - 1.0).abs() > 0.1);
    }

    /// An operating point: the valve in its modes and drive phases, u \[1\], ports, state.
    struct Point {
        name: &'static str,
        valve: PilotOperatedValve,
        u: f64,
        ports: Ports,
        x: [f64; 13],
    }

    /// Points away from every switching surface by far more than the difference steps, so the
    /// central differences stay on one smooth piece.
    fn points() -> Vec<Point> {
        let base = with_gap_dependent_fit(PilotOperatedValve::default());
        let ports = Ports {
            p_s: 21e6,
            p_t: 1e5,
            p_a: 8e6,
            p_b: 6e6,
        };
        let (delta1, delta2) = (base.pilot.ports.delta1, base.pilot.ports.delta2);
        let mut out = Vec::new();

        // Switching drives, a in its on phase, b off with the current still flowing; the pilot
        // 20 µm past the P–A edge (in the notch's circular segment); the main spool moving with
        // P–A and B–T open.
        let mut v = base;
        (v.drive_a.phase, v.drive_a.d_c) = (DrivePhase::On, 0.6);
        (v.drive_b.phase, v.drive_b.d_c) = (DrivePhase::Off, 0.0);
        let mut x = [0.0; 13];
        [x[LAMBDA_A], x[ID_A], x[LAMBDA_B], x[ID_B]] = [0.2, 0.01, 0.05, 0.005];
        [x[X_P], x[V_P], x[P_A], x[P_B]] = [delta2 + 20e-6, 0.02, 18e5, 12e5];
        [x[X_M], x[V_M]] = [1.2e-3, 0.05];
        set_loops(&v, 0.5, &mut x, 1.5, [0.4, 0.2]);
        out.push(Point {
            name: "switching on/off, pilot at the P-A edge, main moving",
            valve: v,
            u: 0.5,
            ports,
            x,
        });

        // Switching drives, a blocked (diodes, eddy current circulating) and b on; the pilot
        // held at its +stop; the main spool inside its overlap moving back.
        let mut v = base;
        v.mode.0 = SpoolMode::AtMax;
        (v.drive_a.phase, v.drive_a.d_c) = (DrivePhase::Blocked, 0.0);
        (v.drive_b.phase, v.drive_b.d_c) = (DrivePhase::On, 0.4);
        let mut x = [0.0; 13];
        let lambda_a = v.drive_a.coil.flux(0.02, v.pilot.x_max);
        [x[LAMBDA_A], x[ID_A], x[LAMBDA_B], x[ID_B]] = [lambda_a, -0.02, 0.15, -0.005];
        [x[X_P], x[V_P], x[P_A], x[P_B]] = [v.pilot.x_max, 0.0, 25e5, 3e5];
        [x[X_M], x[V_M]] = [2e-4, -0.03];
        set_loops(&v, -0.3, &mut x, -1.0, [0.3, 0.6]);
        out.push(Point {
            name: "switching blocked/on, pilot at its stop, main in the overlap",
            valve: v,
            u: -0.3,
            ports,
            x,
        });

        // Averaged drives, both conducting, their duties following the PIs; the pilot beyond
        // the spring's x0 towards −x, P–B open in its notch segment; the main spool on its
        // −stop.
        let mut v = base;
        (v.drive_a.drive, v.drive_b.drive) = (PwmDrive::Averaged, PwmDrive::Averaged);
        v.mode.1 = SpoolMode::AtMin;
        let mut x = [0.0; 13];
        [x[LAMBDA_A], x[ID_A], x[LAMBDA_B], x[ID_B]] = [0.08, 0.002, 0.25, -0.01];
        [x[X_P], x[V_P], x[P_A], x[P_B]] = [-1.5e-3, -0.01, 5e5, 22e5];
        [x[X_M], x[V_M]] = [-v.main.x_max, 0.0];
        set_loops(&v, -0.8, &mut x, -1.8, [0.3, 0.7]);
        out.push(Point {
            name: "averaged, pilot past x0 at -x, main at its -stop",
            valve: v,
            u: -0.8,
            ports,
            x,
        });

        // Averaged drives, a conducting and b blocked; the pilot in its dead zone 10 µm before
        // closing A–T; the main spool moving in +x at small P–A opening.
        let mut v = base;
        (v.drive_a.drive, v.drive_b.drive) = (PwmDrive::Averaged, PwmDrive::Averaged);
        v.drive_b.phase = DrivePhase::Blocked;
        let mut x = [0.0; 13];
        let lambda_b = v.drive_b.coil.flux(0.01, 10e-6 - delta1);
        [x[LAMBDA_A], x[ID_A], x[LAMBDA_B], x[ID_B]] = [0.22, -0.004, lambda_b, -0.01];
        [x[X_P], x[V_P], x[P_A], x[P_B]] = [delta1 - 10e-6, 0.004, 9e5, 14e5];
        [x[X_M], x[V_M]] = [0.8e-3, 0.01];
        set_loops(&v, 0.9, &mut x, 1.9, [0.8, 0.1]);
        out.push(Point {
            name: "averaged on/blocked, pilot at the A-T edge, main just open",
            valve: v,
            u: 0.9,
            ports,
            x,
        });
        out
    }

    /// Dual partials against central differences of the f64 member. Columns are scaled by each
    /// input's magnitude (the valve's `scale()`; 1 for u, 10⁵ Pa for the ports), the step is
    /// 10⁻⁶ of it, and each entry's error is relative to the largest scaled entry of its row.
    /// Tolerance 10⁻⁶: every point is smooth over the steps (measured: at most 2·10⁻⁸).
    #[test]
    fn dual_jacobian_matches_central_differences_and_values_match_f64() {
        const STEP: f64 = 1e-6;
        const TOL: f64 = 1e-6;
        for pt in points() {
            let v = &pt.valve;
            let p = pt.ports;
            let mut inp = [0.0; N_IN];
            inp[..13].copy_from_slice(&pt.x);
            inp[13..].copy_from_slice(&[pt.u, p.p_s, p.p_t, p.p_a, p.p_b]);
            let mut scale = [1e5; N_IN];
            scale[..13].copy_from_slice(&v.scale());
            scale[13] = 1.0;

            let f = eval_f64(v, &inp);
            let d = eval_dual(v, &inp);
            for (k, (dk, fk)) in d.iter().zip(f).enumerate() {
                assert_eq!(dk.re, fk, "{}: output {k}'s value", pt.name);
            }
            let mut fd = [[0.0; N_IN]; N_OUT];
            for j in 0..N_IN {
                let (mut up, mut down) = (inp, inp);
                up[j] += STEP * scale[j];
                down[j] -= STEP * scale[j];
                let (f_up, f_down) = (eval_f64(v, &up), eval_f64(v, &down));
                for i in 0..N_OUT {
                    fd[i][j] = (f_up[i] - f_down[i]) / (2.0 * STEP);
                }
            }
            let mut worst = 0.0f64;
            for i in 0..N_OUT {
                let ad: [f64; N_IN] = std::array::from_fn(|j| d[i].eps[j] * scale[j]);
                let row_max = ad.iter().fold(0.0f64, |m, a| m.max(a.abs()));
                if row_max == 0.0 {
                    assert!(fd[i].iter().all(|&e| e == 0.0), "{}: row {i}", pt.name);
                    continue;
                }
                for j in 0..N_IN {
                    let err = (ad[j] - fd[i][j]).abs() / row_max;
                    worst = worst.max(err);
                    assert!(
                        err < TOL,
                        "{}: d out {i} / d in {j}: dual {} vs differences {} (row max {row_max})",
                        pt.name,
                        ad[j],
                        fd[i][j]
                    );
                }
            }
            eprintln!("{}: largest relative error {worst:.1e}", pt.name);
        }
    }
}
