//! Parts of the pilot-operated proportional directional valve of seed 002 (Zhang et al., IEEE
//! Access 2018, DOI 10.1109/ACCESS.2018.2844164): the anti-unloading PWM drive (eq. 5–8)
//! feeding the flux-linkage solenoid (9–24) as a hybrid sub-model, the pilot U-notch areas
//! (29) and port schedule (30), the pilot spring (2), and the main stage's control chambers
//! (33); [`valve`] assembles them with the pilot and main spools and their controllers.
//!
//! Sign conventions: the pilot at +x_p feeds chamber A (P→A past the overlap Δ2) and keeps
//! B→T open; chamber A drives the main spool to −x_m (seed 002 Fig. 12, pitfall 10).

pub mod valve;

use crate::ad::Real;
use crate::components::chamber::Fluid;
use fmu_derive::Enumeration;
use std::f64::consts::PI;
use valve::PilotOperatedValve;

/// The anti-unloading drive of Fig. 3: supply U_s through FETs while the PWM is high, the
/// reversed supply through the diodes while low until the current is zero.
#[derive(Clone, Copy, Debug)]
pub struct Pwm {
    /// PWM frequency f_p \[Hz\] (seed 002: 2000 "normally used").
    pub f_p: f64,
    /// Optocoupler/FET shut-off delay t_d \[s\] (seed 002: ≈ 26 µs).
    pub t_d: f64,
    /// Supply voltage U_s \[V\] (not given; 24 V chosen).
    pub u_s: f64,
    /// On-phase series resistance R_on (FETs and R0) \[Ω\] (not given).
    pub r_on: f64,
    /// Off-phase series resistance R_off (diodes and R0) \[Ω\] (not given).
    pub r_off: f64,
}

impl Default for Pwm {
    fn default() -> Self {
        Pwm {
            f_p: PilotOperatedValve::F_PWM_START,
            t_d: 26e-6,
            u_s: PilotOperatedValve::U_S_START,
            r_on: 0.5,
            r_off: 1.0,
        }
    }
}

impl Pwm {
    /// Output duty cycle (5): the shut-off delay lengthens every pulse by t_d; none without a
    /// pulse, at most the whole period.
    pub fn duty_out<T: Real>(&self, d_c: T) -> T {
        if d_c <= 0.0 {
            T::cst(0.0)
        } else {
            (d_c + self.t_d * self.f_p).min(T::cst(1.0))
        }
    }
    /// The mean output duty of the averaged drive \[1\]: (5), but with the jump of t_d·f_p at
    /// d_c = 0 spread over 0 < d_c < t_d·f_p (D = 2 d_c there), as a PWM alternating between
    /// periods without and with a shortest pulse averages. Continuous, so a current PI that
    /// settles at zero duty does not chatter on a jump of the averaged voltage.
    pub fn averaged_duty_out<T: Real>(&self, d_c: T) -> T {
        let delay = self.t_d * self.f_p;
        if d_c <= 0.0 {
            T::cst(0.0)
        } else if d_c < delay {
            d_c * 2.0
        } else {
            self.duty_out(d_c)
        }
    }
    /// Voltage on the solenoid \[V\] (7, 8) with the current `i` \[A\]; `on` = the PWM is high.
    pub fn voltage<T: Real>(&self, on: bool, i: T) -> T {
        if on {
            T::cst(self.u_s) - i * self.r_on
        } else if i > 0.0 {
            T::cst(-self.u_s) - i * self.r_off
        } else {
            T::cst(0.0)
        }
    }
}

/// Coefficients, lowest power first, of p(x) = c0 + c1 x + c2 x² + … (Horner).
fn poly<T: Real>(c: &[f64], x: T) -> T {
    c.iter().rev().fold(T::cst(0.0), |acc, &k| acc * x + k)
}

/// The solenoid's fitted model (9)–(24): coil resistance, i_L(λ, x_p) = f3 λ³ + f1 λ, the
/// dissipative (eddy) branch T_s di_d/dt + i_d = K_s u_L (18 read as a first-order lag,
/// pitfall 14), and F_m = h3 λ⁶ + h2 λ⁴ + h1 λ². Each coefficient is a polynomial in x_p
/// \[m\] (16, 17, 19, 20, 22–24), lowest power first.
///
/// The seed's fitted values are in the missing half of its Table 1. The defaults are chosen
/// so the current step rises in ≈ 50 ms and falls in ≈ 5 ms as in its Fig. 20 (C35): an
/// incremental inductance of 0.18 H at zero flux (f10 = 5.5 A/Wb), a mild cubic term, a 100 Ω
/// eddy branch with a 1 ms lag, 10 Ω coil, and 300 N/Wb² (≈ 50 N at 2 A); no x_p dependence.
#[derive(Clone, Copy, Debug)]
pub struct SolenoidFit {
    /// Coil resistance R \[Ω\].
    pub r: f64,
    /// f1(x_p) = f10 + f11 x_p [A/Wb] (16).
    pub f1: [f64; 2],
    /// f3(x_p) [A/Wb³] (17).
    pub f3: [f64; 4],
    /// K_s(x_p) \[S\] (19).
    pub k_s: [f64; 5],
    /// T_s(x_p) \[s\] (20).
    pub t_s: [f64; 5],
    /// h1, h2, h3 (x_p) [N/Wb², N/Wb⁴, N/Wb⁶] (22–24).
    pub h: [[f64; 4]; 3],
}

impl Default for SolenoidFit {
    fn default() -> Self {
        SolenoidFit {
            r: 10.0,
            f1: [5.5, 0.0],
            f3: [5.0, 0.0, 0.0, 0.0],
            k_s: [0.01, 0.0, 0.0, 0.0, 0.0],
            t_s: [1e-3, 0.0, 0.0, 0.0, 0.0],
            h: [[300.0, 0.0, 0.0, 0.0], [0.0; 4], [0.0; 4]],
        }
    }
}

impl SolenoidFit {
    /// Energy-restoring current i_L \[A\] at flux linkage λ \[Wb\] (15).
    pub fn i_l<T: Real>(&self, lambda: T, x_p: T) -> T {
        poly(&self.f3, x_p) * lambda.powi(3) + poly(&self.f1, x_p) * lambda
    }
    /// ∂i_L/∂λ [A/Wb], the inverse incremental inductance.
    fn di_l<T: Real>(&self, lambda: T, x_p: T) -> T {
        poly(&self.f3, x_p) * 3.0 * lambda * lambda + poly(&self.f1, x_p)
    }
    /// Flux linkage \[Wb\] carrying the restoring current `i` \[A\]: the root of (15), monotone
    /// for f1, f3 > 0 (C36), by Newton from the linear guess.
    pub fn flux(&self, i: f64, x_p: f64) -> f64 {
        let mut lambda = i / poly(&self.f1, x_p);
        for _ in 0..50 {
            let step = (self.i_l(lambda, x_p) - i) / self.di_l(lambda, x_p);
            lambda -= step;
            if step.abs() <= 1e-15 * lambda.abs() {
                break;
            }
        }
        lambda
    }
    /// Solenoid force F_m \[N\] at flux linkage λ (21).
    pub fn force<T: Real>(&self, lambda: T, x_p: T) -> T {
        let l2 = lambda * lambda;
        let [h1, h2, h3] = self.h.map(|c| poly(&c, x_p));
        ((h3 * l2 + h2) * l2 + h1) * l2
    }
    /// Flux linkage \[Wb\] ≥ 0 giving the force `f` \[N\] ≥ 0 (21): F_m is a cubic in λ², monotone
    /// for h1, h2, h3 ≥ 0, solved by Newton from its h1 term.
    pub fn flux_for_force(&self, f: f64, x_p: f64) -> f64 {
        let [h1, h2, h3] = self.h.map(|c| poly(&c, x_p));
        let mut s = f.max(0.0) / h1;
        for _ in 0..50 {
            let step = (((h3 * s + h2) * s + h1) * s - f) / ((3.0 * h3 * s + 2.0 * h2) * s + h1);
            s -= step;
            if step.abs() <= 1e-15 * s.abs() {
                break;
            }
        }
        s.max(0.0).sqrt()
    }
}

/// What the drive is doing: PWM high, PWM low with the current still flowing back against the
/// supply, or PWM low with the current blocked at zero by the diodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrivePhase {
    On,
    Off,
    Blocked,
}

/// The PWM drive and the solenoid as one hybrid sub-model. States: flux linkage λ \[Wb\],
/// eddy current i_d \[A\]. Its discrete state is the phase and the start of the current PWM
/// period; the switching instants are events of the time, the current zero an event of the
/// state.
#[derive(Clone, Copy, Debug)]
pub struct PwmSolenoid {
    pub pwm: Pwm,
    pub coil: SolenoidFit,
    /// Control duty cycle D_c \[1\] for the coming periods.
    pub d_c: f64,
    pub phase: DrivePhase,
    /// Start of the PWM period under way \[s\].
    pub t_period: f64,
    /// Switching, or averaged over a PWM period (see [`Self::averaged_voltage`]): the phase is
    /// then `On` (conducting) or `Blocked`, and the duty follows `d_c` continuously.
    pub drive: PwmDrive,
}

/// How the solenoid drives are modelled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Enumeration)]
#[enumeration(name = "PwmDrive")]
pub enum PwmDrive {
    /// each drive switches on and off every PWM period (two events per period, the duty sampled
    /// at each period start)
    #[default]
    Switching,
    /// the drive's voltage averaged over a period with the duty following the current PI
    /// continuously (no PWM events, valid while the coil current conducts all period)
    Averaged,
}

impl PwmSolenoid {
    /// True for the drive averaged over a PWM period.
    pub fn averaged(&self) -> bool {
        self.drive == PwmDrive::Averaged
    }

    pub fn new(pwm: Pwm, coil: SolenoidFit, d_c: f64) -> Self {
        PwmSolenoid {
            pwm,
            coil,
            d_c,
            phase: if pwm.duty_out(d_c) > 0.0 {
                DrivePhase::On
            } else {
                DrivePhase::Blocked
            },
            t_period: 0.0,
            drive: PwmDrive::Switching,
        }
    }
    /// Mean solenoid voltage over a PWM period \[V\] at control duty `d_c` \[1\] and current `i`
    /// \[A\] while the current conducts all period (its ripple small against its mean):
    /// D_out (U_s − R_on i) + (1 − D_out)(−U_s − R_off i) from (7), (8). Below D_out ≈ 1/2
    /// (+ the resistive drop) it drives the current to zero, where the diodes block: the
    /// switching drive then conducts only part of each period with a small, ripple-sized mean
    /// current that this mean neglects.
    pub fn averaged_voltage<T: Real>(&self, d_c: T, i: T) -> T {
        let (p, d) = (&self.pwm, self.pwm.averaged_duty_out(d_c));
        d * (T::cst(p.u_s) - i * p.r_on) + (T::cst(1.0) - d) * (T::cst(-p.u_s) - i * p.r_off)
    }
    /// Coil current i = i_L + i_d \[A\] at the armature position `x_p` \[m\] (the fit's own
    /// axis: the pilot position for solenoid a, its mirror for b).
    pub fn current<T: Real>(&self, x: &[T; 2], x_p: T) -> T {
        self.coil.i_l(x[0], x_p) + x[1]
    }
    /// Voltage on the solenoid u_s \[V\] in the current phase (6–8).
    pub fn voltage<T: Real>(&self, x: &[T; 2], x_p: T) -> T {
        self.voltage_at(self.current(x, x_p))
    }
    /// [`Self::voltage`] at the coil current `i` \[A\].
    fn voltage_at<T: Real>(&self, i: T) -> T {
        match self.phase {
            DrivePhase::On => self.pwm.voltage(true, i),
            DrivePhase::Off => self.pwm.voltage(false, i),
            DrivePhase::Blocked => T::cst(0.0),
        }
    }
    /// dλ/dt and di_d/dt at the drive's own control duty `self.d_c` (see
    /// [`Self::rhs_at_duty`]).
    pub fn rhs<T: Real>(&self, x: &[T; 2], x_p: T, dx: &mut [T; 2]) {
        self.rhs_at_duty(T::cst(self.d_c), x, x_p, dx);
    }
    /// dλ/dt and di_d/dt with the control duty `d_c` \[1\], which only the averaged drive
    /// follows continuously (a valve's current PI makes it a function of the state); the
    /// switching drive's voltage is set by its phase. Driven: u_L = u_s − R i (9, 10). Blocked
    /// (i ≡ 0, the eddy current circulates through the restoring branch): d(i_L + i_d)/dt = 0
    /// gives λ̇ = i_d / (T_s ∂i_L/∂λ + K_s), the armature at `x_p` \[m\] held for the instant
    /// (the motional term ∂i_L/∂x_p · ẋ_p is outside the seed's (15)–(20)).
    pub fn rhs_at_duty<T: Real>(&self, d_c: T, x: &[T; 2], x_p: T, dx: &mut [T; 2]) {
        let (k_s, t_s) = (poly(&self.coil.k_s, x_p), poly(&self.coil.t_s, x_p));
        let u_l = match self.phase {
            DrivePhase::Blocked => x[1] / (self.coil.di_l(x[0], x_p) * t_s + k_s),
            _ => {
                let i = self.current(x, x_p);
                let u_s = if self.averaged() {
                    self.averaged_voltage(d_c, i)
                } else {
                    self.voltage_at(i)
                };
                u_s - i * self.coil.r
            }
        };
        *dx = [u_l, (u_l * k_s - x[1]) / t_s];
    }
    /// End of the high time of the period under way \[s\].
    fn t_off(&self) -> f64 {
        self.t_period + self.pwm.duty_out(self.d_c) / self.pwm.f_p
    }
    /// Starts the periods at `t0` \[s\]; refuses a time whose resolution (one ulp) exceeds a
    /// millionth of the period, where the switching instants could not be told apart.
    pub fn start_at(&mut self, t0: f64) -> Result<(), String> {
        let period = 1.0 / self.pwm.f_p;
        let ulp = t0.abs() * f64::EPSILON;
        if !self.averaged() && ulp > 1e-6 * period {
            return Err(format!(
                "start time {t0} s: at this time a double resolves {ulp:e} s, too coarse for \
                 the {} Hz PWM period of the switching drive (|start time| at most {:e} s, or \
                 valve.pilot.drive = averaged)",
                self.pwm.f_p,
                1e-6 * period / f64::EPSILON
            ));
        }
        self.t_period = t0;
        Ok(())
    }
    /// Start of the next period \[s\].
    fn t_next(&self) -> f64 {
        self.t_period + 1.0 / self.pwm.f_p
    }
    /// Event functions (≤ 0 while the phase holds).
    pub fn events(&self, t: f64, x: &[f64; 2], x_p: f64, g: &mut dyn FnMut(f64)) {
        if self.averaged() {
            // Conducting until the current reaches zero; blocked until the mean voltage at
            // zero current turns positive.
            return match self.phase {
                DrivePhase::Blocked => g(self.averaged_voltage(self.d_c, 0.0)),
                _ => g(-self.current(x, x_p)),
            };
        }
        match self.phase {
            DrivePhase::On => g(t - self.t_off().min(self.t_next())),
            DrivePhase::Off => {
                g(t - self.t_next());
                g(-self.current(x, x_p));
            }
            DrivePhase::Blocked => g(t - self.t_next()),
        }
    }
    /// Applies the switching rules at t; true if the phase changed.
    pub fn settle(&mut self, t: f64, x: &mut [f64; 2], x_p: f64) -> bool {
        let before = self.phase;
        if self.averaged() {
            if self.phase == DrivePhase::Blocked && self.averaged_voltage(self.d_c, 0.0) > 0.0 {
                self.phase = DrivePhase::On;
            } else if self.phase != DrivePhase::Blocked
                && self.current(x, x_p) <= 0.0
                && self.averaged_voltage(self.d_c, 0.0) <= 0.0
            {
                self.phase = DrivePhase::Blocked;
                x[0] = self.coil.flux(-x[1], x_p);
            }
            return self.phase != before;
        }
        let period = 1.0 / self.pwm.f_p;
        // A new period: the drive switches on (D_out > 0) or stays off. One jump to the period
        // holding t (a loop of additions never ends where t cannot resolve the period).
        if t >= self.t_next() - 1e-12 * period {
            let n = ((t - self.t_period) / period + 1e-12).floor().max(1.0);
            self.t_period += n * period;
            if self.pwm.duty_out(self.d_c) > 0.0 {
                self.phase = DrivePhase::On;
            }
        }
        if self.phase == DrivePhase::On && self.pwm.duty_out(self.d_c) < 1.0 && t >= self.t_off() {
            self.phase = DrivePhase::Off;
        }
        if self.phase == DrivePhase::Off && self.current(x, x_p) <= 0.0 {
            self.phase = DrivePhase::Blocked;
            // The diode takes over at exactly zero current: i_L = −i_d.
            x[0] = self.coil.flux(-x[1], x_p);
        }
        self.phase != before
    }
}

/// Opening area \[m²\] of `n_k` U-notches of radius `r_u` \[m\] opened by `y_m` \[m\] past their edge
/// (29): a circular segment up to y = R_u, then the semicircle plus a rectangle 2R_u wide.
/// Its slope dA/dy is the width of the opening at y, n_k times the chord 2R_u √(s (2 − s))
/// with s = y/R_u (continuous at y = R_u), given by hand as the segment's acos is not in
/// [`Real`].
pub fn u_notch_area<T: Real>(n_k: f64, r_u: f64, y_m: T) -> T {
    let y = y_m.re();
    let (area, width) = if y <= 0.0 {
        (0.0, 0.0)
    } else if y <= r_u {
        let c = (1.0 - y / r_u).clamp(-1.0, 1.0);
        let s = y / r_u;
        let half_chord = (s * (2.0 - s)).max(0.0).sqrt(); // [R_u]
        let area = n_k * r_u * r_u * (libm::acos(c) - c * half_chord);
        (area, n_k * 2.0 * r_u * half_chord)
    } else {
        let area = n_k * (PI * r_u * r_u / 2.0 + 2.0 * r_u * (y - r_u));
        (area, n_k * 2.0 * r_u)
    };
    y_m.chain(area, width)
}

/// The pilot's four control edges (30): notch counts, notch radius, the A/B–T underlap Δ1
/// and the P–A/B overlap Δ2 (seed 002: Δ2 = 1.10 mm, Δ1 = 45 % and Δ2 = 55 % of a 2.0 mm
/// stroke, so Δ1 = 0.90 mm).
#[derive(Clone, Copy, Debug)]
pub struct PilotPorts {
    pub n_pa: f64,
    pub n_at: f64,
    pub n_pb: f64,
    pub n_bt: f64,
    /// Notch radius R_u \[m\] (not given; 0.5 mm chosen).
    pub r_u: f64,
    /// Underlap Δ1 \[m\].
    pub delta1: f64,
    /// Overlap Δ2 \[m\].
    pub delta2: f64,
}

impl Default for PilotPorts {
    fn default() -> Self {
        PilotPorts {
            n_pa: 2.0,
            n_at: 2.0,
            n_pb: 2.0,
            n_bt: 2.0,
            r_u: 0.5e-3,
            delta1: 0.90e-3,
            delta2: 1.10e-3,
        }
    }
}

/// Open areas \[m²\] of the pilot edges at one position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PilotAreas<T = f64> {
    pub pa: T,
    pub at: T,
    pub pb: T,
    pub bt: T,
}

impl PilotPorts {
    /// Areas at pilot position `x_p` \[m\] (30): A–T and B–T open at the centre, P–A and P–B
    /// closed; +x_p closes A–T at Δ1 and opens P–A at Δ2.
    pub fn areas<T: Real>(&self, x_p: T) -> PilotAreas<T> {
        PilotAreas {
            pa: u_notch_area(self.n_pa, self.r_u, x_p - self.delta2),
            at: u_notch_area(self.n_at, self.r_u, T::cst(self.delta1) - x_p),
            pb: u_notch_area(self.n_pb, self.r_u, T::cst(-self.delta2) - x_p),
            bt: u_notch_area(self.n_bt, self.r_u, x_p + self.delta1),
        }
    }
}

/// The pilot's centring springs (2): both act up to the structural stroke x0, one beyond it.
#[derive(Clone, Copy, Debug)]
pub struct PilotSpring {
    /// Rate of each spring k_p [N/m].
    pub k_p: f64,
    /// Stroke where one spring is blocked x0 \[m\].
    pub x0: f64,
    /// Force offset F_pk0 beyond x0 \[N\] (continuous iff F_pk0 = k_p x0).
    pub f_pk0: f64,
}

impl PilotSpring {
    /// Restoring force \[N\] along +x_p of the spring: 2k_p|x|·sgn x inside x0, (k_p|x| +
    /// F_pk0)·sgn x beyond (2, read as pitfall 12 says). Its slope, the rate 2k_p or k_p, is
    /// given by hand: through |x| and copysign the chain rule would give −2k_p at x_p = −0.
    pub fn force<T: Real>(&self, x_p: T) -> T {
        let x = x_p.re();
        let a = x.abs();
        let (f, rate) = if a < self.x0 {
            (2.0 * self.k_p * a, 2.0 * self.k_p)
        } else {
            (self.k_p * a + self.f_pk0, self.k_p)
        };
        x_p.chain(f.copysign(x), rate)
    }
}

/// The main stage's two control chambers (33), with the sign of the spool's displacement
/// term opposite in B (pitfall 11: A is compressed when B expands). Pressures are absolute;
/// the free-air fraction of chamber.rs gives the cavitation floor when a chamber is emptied
/// faster than its edges refill it.
#[derive(Clone, Copy, Debug)]
pub struct ControlChambers {
    /// Volumes V_a, V_b \[m³\] (seed 002: 1.02·10⁻⁵, 1.17·10⁻⁵).
    pub v_a: f64,
    pub v_b: f64,
    /// Effective bulk modulus of the air-free oil β_e \[Pa\] (seed 002: 1.0·10⁹) and the free-air
    /// fraction at 1 bar \[1\].
    pub fluid: Fluid,
    /// Leakage coefficient C_ep [m³/(s·Pa)] (seed 002: 1.11·10⁻¹³).
    pub c_ep: f64,
    /// Acting area A_v \[m²\] (seed 002: 6.16·10⁻⁴).
    pub a_v: f64,
}

impl Default for ControlChambers {
    fn default() -> Self {
        ControlChambers {
            v_a: 1.02e-5,
            v_b: 1.17e-5,
            fluid: Fluid {
                rho: Fluid::RHO_START,
                nu: Fluid::NU_START,
                beta: 1.0e9,
                air_fraction: 1e-5,
            },
            c_ep: 1.11e-13,
            a_v: 6.16e-4,
        }
    }
}

impl ControlChambers {
    /// dP_a/dt, dP_b/dt [Pa/s] for pilot inflows q_a, q_b [m³/s], main-spool velocity v_m
    /// [m/s] and leakage to the drain at `p_drain` \[Pa\]: q_a = A_v ẋ_m + C_ep (P_a − p_d) +
    /// (V_a/β) Ṗ_a, q_b = −A_v ẋ_m + C_ep (P_b − p_d) + (V_b/β) Ṗ_b.
    pub fn pressure_rates<T: Real>(
        &self,
        q_a: T,
        q_b: T,
        p_a: T,
        p_b: T,
        v_m: T,
        p_drain: T,
    ) -> (T, T) {
        let f = &self.fluid;
        (
            f.pressure_rate(
                p_a,
                self.v_a,
                q_a - v_m * self.a_v - (p_a - p_drain) * self.c_ep,
            ),
            f.pressure_rate(
                p_b,
                self.v_b,
                q_b + v_m * self.a_v - (p_b - p_drain) * self.c_ep,
            ),
        )
    }
    /// Leakage decay time constants V/(β C_ep) \[s\] of A and B with the pilot closed.
    pub fn leak_time_constants(&self) -> (f64, f64) {
        let t = |v: f64| v / (self.fluid.beta * self.c_ep);
        (t(self.v_a), t(self.v_b))
    }
    /// Oil-spring stiffness on the main spool β A_v² (1/V_a + 1/V_b) [N/m].
    pub fn oil_stiffness(&self) -> f64 {
        self.fluid.beta * self.a_v * self.a_v * (1.0 / self.v_a + 1.0 / self.v_b)
    }
}
