//! Seed 002's pilot-operated proportional valve (claims C34–C38, C40, C41, C44–C47 of
//! docs/model.md, References): the PWM drive and solenoid and the assembled valve
//! through the integrator, the other parts as functions.

use servo_cylinder::components::valves::pilot_operated::{
    u_notch_area, ControlChambers, DrivePhase, PilotPorts, PilotSpring, Pwm, PwmSolenoid,
    SolenoidFit,
};
use servo_cylinder::solver::{HybridSystem, Rosenbrock};

/// The drive and solenoid as a system of their own, the armature held at x_p \[m\] (field 1).
struct Drive(PwmSolenoid, f64);

impl HybridSystem<2> for Drive {
    fn rhs(&self, _: f64, x: &[f64; 2], dx: &mut [f64; 2]) {
        self.0.rhs(x, self.1, dx);
    }
    fn events(&self, t: f64, x: &[f64; 2], g: &mut dyn FnMut(f64)) {
        self.0.events(t, x, self.1, g);
    }
    type Switch = &'static str;
    fn settle(&mut self, t: f64, x: &mut [f64; 2]) -> Option<&'static str> {
        self.0.settle(t, x, self.1).then_some(match self.0.phase {
            DrivePhase::On => "on",
            DrivePhase::Off => "off",
            DrivePhase::Blocked => "blocked",
        })
    }
    fn admissible(&self, x: &[f64; 2]) -> bool {
        x.iter().all(|v| v.is_finite())
    }
    fn scale(&self) -> [f64; 2] {
        [0.1, 0.1]
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

/// Runs the drive at duty `d_c` from (t, x) to `t_end`, sampling the current at every PWM
/// period start and collecting the switches.
fn drive(
    sys: &mut Drive,
    solver: &mut Rosenbrock<2>,
    t: &mut f64,
    x: &mut [f64; 2],
    d_c: f64,
    t_end: f64,
    switches: &mut Vec<(f64, String)>,
) -> Vec<(f64, f64)> {
    sys.0.d_c = d_c;
    let period = 1.0 / sys.0.pwm.f_p;
    let mut samples = Vec::new();
    while *t < t_end - 1e-12 {
        let next = ((*t / period).round() + 1.0) * period;
        let mut log = |tt: f64, what: &str| switches.push((tt, what.to_string()));
        solver
            .integrate(sys, t, x, next.min(t_end), &mut Some(&mut log))
            .expect("integration");
        samples.push((*t, sys.0.current(x, sys.1)));
    }
    samples
}

#[test]
fn c34_output_duty_drifts_by_the_shut_off_delay() {
    let pwm = Pwm::default();
    // 26 µs at 2 kHz: +0.052, so 0.55 → 0.602; none at 0; saturation from 0.948.
    assert!((pwm.duty_out(0.55) - 0.602).abs() < 1e-12);
    assert_eq!(pwm.duty_out(0.0), 0.0);
    assert!((pwm.duty_out(1e-9) - 0.052).abs() < 1e-8);
    assert_eq!(pwm.duty_out(0.948 + 1e-9), 1.0);
    assert!(pwm.duty_out(0.947) < 1.0);
    // The averaged drive's mean duty is continuous: the delay's jump at 0 is spread over
    // (0, 0.052) and meets (5) there.
    assert_eq!(pwm.averaged_duty_out(0.0), 0.0);
    assert!((pwm.averaged_duty_out(0.026) - 0.052).abs() < 1e-12);
    assert!((pwm.averaged_duty_out(0.052 - 1e-12) - pwm.duty_out(0.052)).abs() < 1e-11);
    assert_eq!(pwm.averaged_duty_out(0.55), pwm.duty_out(0.55));
    // Through the integrator: the high time of each period is D_out·T to 1e-6 of T.
    let mut sys = Drive(PwmSolenoid::new(pwm, SolenoidFit::default(), 0.55), 0.0);
    let mut solver = Rosenbrock::new(1e-8);
    solver.h_max = 1e-4;
    let (mut t, mut x) = (0.0, [0.0, 0.0]);
    let mut switches = Vec::new();
    drive(
        &mut sys,
        &mut solver,
        &mut t,
        &mut x,
        0.55,
        0.02,
        &mut switches,
    );
    let period = 5e-4;
    let offs: Vec<f64> = switches
        .iter()
        .filter(|s| s.1 == "off")
        .map(|s| s.0)
        .collect();
    assert!(offs.len() >= 39, "{} off switches", offs.len());
    for t_off in offs {
        let high = t_off - (t_off / period).floor() * period;
        assert!(
            (high / period - 0.602).abs() < 1e-6,
            "high fraction {}",
            high / period
        );
    }
}

#[test]
fn c35_reverse_voltage_drive_current_never_negative_and_falls_fast() {
    let pwm = Pwm::default();
    // (7), (8): on u = U_s − i R_on; off u = −U_s − i R_off while i > 0, then 0.
    assert_eq!(pwm.voltage(true, 2.0), 24.0 - 2.0 * 0.5);
    assert_eq!(pwm.voltage(false, 2.0), -24.0 - 2.0 * 1.0);
    assert_eq!(pwm.voltage(false, 0.0), 0.0);
    let d_c = 0.66;
    let mut sys = Drive(PwmSolenoid::new(pwm, SolenoidFit::default(), d_c), 0.0);
    let mut solver = Rosenbrock::new(1e-8);
    solver.h_max = 1e-4;
    let (mut t, mut x) = (0.0, [0.0, 0.0]);
    let mut sw = Vec::new();
    let on = drive(&mut sys, &mut solver, &mut t, &mut x, d_c, 0.3, &mut sw);
    let i_final = on.last().unwrap().1;
    let rise = on.iter().find(|s| s.1 >= 0.95 * i_final).unwrap().0;
    let off = drive(&mut sys, &mut solver, &mut t, &mut x, 0.0, 0.4, &mut sw);
    // The fall ends where the diodes block (the current-zero event).
    let fall = sw.iter().find(|s| s.0 > 0.3 && s.1 == "blocked").unwrap().0 - 0.3;
    let min_i = on.iter().chain(&off).map(|s| s.1).fold(f64::MAX, f64::min);
    eprintln!(
        "C35: i_final {i_final:.3} A, rise to 95 % {:.1} ms, fall to 0 {:.1} ms, ratio {:.1}, min i {min_i:.2e}",
        rise * 1e3,
        fall * 1e3,
        rise / fall
    );
    // Paper: ≈ 50 ms up, ≈ 5 ms down (Fig. 20), ±30 %.
    assert!(min_i >= -1e-12, "negative current {min_i}");
    assert!(rel(rise, 50e-3) < 0.3 && rel(fall, 5e-3) < 0.3);
    assert!((7.0..13.0).contains(&(rise / fall)));
    assert_eq!(sys.0.phase, DrivePhase::Blocked);
}

#[test]
fn c36_full_duty_settles_on_the_resistive_current() {
    let pwm = Pwm::default();
    // The default fit, and one whose coefficients move with the armature held at 1.5 mm: the
    // DC current is resistive either way, its flux linkage the fit's at that position.
    let gap = SolenoidFit {
        f1: [5.5, 800.0],
        f3: [5.0, 500.0, 2e5, 0.0],
        k_s: [0.01, 2.0, 0.0, 0.0, 0.0],
        t_s: [1e-3, 0.1, 0.0, 0.0, 0.0],
        ..SolenoidFit::default()
    };
    for (coil, x_p) in [(SolenoidFit::default(), 0.0), (gap, 1.5e-3)] {
        let mut sys = Drive(PwmSolenoid::new(pwm, coil, 1.0), x_p);
        let mut solver = Rosenbrock::new(1e-10);
        solver.h_max = 1e-3;
        let (mut t, mut x) = (0.0, [0.0, 0.0]);
        solver
            .integrate(&mut sys, &mut t, &mut x, 0.5, &mut None)
            .unwrap();
        // DC: u_L = 0, i_d = 0, i = i_L = u_s/R with u_s = U_s − i R_on.
        let i = sys.0.current(&x, x_p);
        let u_s = sys.0.voltage(&x, x_p);
        assert!(rel(i, 24.0 / (10.0 + 0.5)) < 1e-6 && rel(i, u_s / coil.r) < 1e-6);
        assert!(x[1].abs() < 1e-6 * i);
        // λ is the root of f3 λ³ + f1 λ = i at the armature's position.
        assert!(rel(x[0], coil.flux(i, x_p)) < 1e-6, "x_p = {x_p}");
        assert!(rel(coil.i_l(coil.flux(i, x_p), x_p), i) < 1e-12);
    }
    // The gap terms matter at 1.5 mm: the flux differs from the fit's at x_p = 0 by > 10 %.
    let i = 24.0 / 10.5;
    assert!(rel(gap.flux(i, 1.5e-3), gap.flux(i, 0.0)) > 0.1);
}

#[test]
fn c38_pilot_spring_slopes_and_continuity() {
    let s = PilotSpring {
        k_p: 10e3,
        x0: 0.5e-3,
        f_pk0: 5.0,
    };
    let slope = |x: f64| (s.force(x + 1e-7) - s.force(x - 1e-7)) / 2e-7;
    assert!(rel(slope(0.2e-3), 20e3) < 1e-9 && rel(slope(1.0e-3), 10e3) < 1e-9);
    for x in [0.1e-3, 0.7e-3, 1.5e-3] {
        assert_eq!(s.force(-x), -s.force(x));
    }
    // F_pk0 = k_p x0: continuous at x0; otherwise a jump of k_p x0 − F_pk0.
    let jump = |s: &PilotSpring| s.force(s.x0) - s.force(s.x0 * (1.0 - 1e-12));
    assert!(jump(&s).abs() < 1e-6);
    let t = PilotSpring { f_pk0: 8.0, ..s };
    assert!((jump(&t) - 3.0).abs() < 1e-6);
}

#[test]
fn c40_u_notch_area() {
    let (n, r) = (2.0, 0.5e-3);
    assert_eq!(u_notch_area(n, r, 0.0), 0.0);
    assert_eq!(u_notch_area(n, r, -1e-4), 0.0);
    let half = n * std::f64::consts::PI * r * r / 2.0;
    assert!(rel(u_notch_area(n, r, r), half) < 1e-12);
    // Continuous slope 2 n R_u at y = R_u, linear beyond.
    let d = 1e-9;
    let below = (u_notch_area(n, r, r) - u_notch_area(n, r, r - d)) / d;
    let above = (u_notch_area(n, r, r + d) - u_notch_area(n, r, r)) / d;
    assert!(rel(below, 2.0 * n * r) < 1e-5 && rel(above, 2.0 * n * r) < 1e-6);
    assert!(
        rel(
            u_notch_area(n, r, 3.0 * r) - u_notch_area(n, r, 2.0 * r),
            2.0 * n * r * r
        ) < 1e-9
    );
    // Small openings: A ≈ n (4√2/3) √R_u y^{3/2}.
    let y = 1e-4 * r;
    let small = n * 4.0 * 2f64.sqrt() / 3.0 * r.sqrt() * y.powf(1.5);
    assert!(rel(u_notch_area(n, r, y), small) < 1e-3);
}

#[test]
fn c41_pilot_port_schedule_has_the_dead_zone() {
    let p = PilotPorts::default();
    // Seed 002: Δ2 = 1.10 mm; Δ1 = 0.45 · 2.0 mm.
    assert!((p.delta2 - 1.10e-3).abs() < 1e-15 && (p.delta1 - 0.90e-3).abs() < 1e-15);
    let a = p.areas(0.0);
    assert!(a.at > 0.0 && a.bt > 0.0 && a.pa == 0.0 && a.pb == 0.0);
    // +x_p: A–T closes at Δ1, P–A opens at Δ2, B–T stays open; A is isolated in between.
    assert!(p.areas(0.89e-3).at > 0.0 && p.areas(0.91e-3).at == 0.0);
    for x in [0.91e-3, 1.0e-3, 1.09e-3] {
        let a = p.areas(x);
        assert!(a.pa == 0.0 && a.at == 0.0 && a.bt > 0.0, "{x}: {a:?}");
    }
    assert!(p.areas(1.11e-3).pa > 0.0);
    // The mirror for −x_p.
    for x in [0.5e-3, 1.0e-3, 1.5e-3] {
        let (a, b) = (p.areas(x), p.areas(-x));
        assert_eq!((a.pa, a.at, a.pb, a.bt), (b.pb, b.bt, b.pa, b.at));
    }
}

#[test]
fn c44_control_chamber_leakage_and_oil_stiffness() {
    let c = ControlChambers::default();
    let (ta, tb) = c.leak_time_constants();
    assert!((ta * 1e3 - 91.9).abs() < 0.05 && (tb * 1e3 - 105.4).abs() < 0.05);
    assert!(rel(c.oil_stiffness(), 6.96e7) < 1e-3);
    // Pilot closed, main spool held: the pressures decay as exp(−t/τ) (fit over 2 τ_A, 1 %).
    let mut sys = Chambers(c);
    let mut solver = Rosenbrock::new(1e-9);
    let (mut t, mut p) = (0.0, [5e6, 4e6]);
    solver
        .integrate(&mut sys, &mut t, &mut p, 2.0 * ta, &mut None)
        .unwrap();
    let (fit_a, fit_b) = (-t / (p[0] / 5e6).ln(), -t / (p[1] / 4e6).ln());
    assert!(
        rel(fit_a, ta) < 1e-2 && rel(fit_b, tb) < 1e-2,
        "{fit_a} {fit_b}"
    );
    // Spool motion compresses one chamber and expands the other.
    let (ra, rb) = c.pressure_rates(0.0, 0.0, 1e6, 1e6, 0.01, 0.0);
    assert!(ra < 0.0 && rb > 0.0);
}

/// The control chambers with the pilot closed and the main spool held.
struct Chambers(ControlChambers);

impl HybridSystem<2> for Chambers {
    fn rhs(&self, _: f64, x: &[f64; 2], dx: &mut [f64; 2]) {
        let (a, b) = self.0.pressure_rates(0.0, 0.0, x[0], x[1], 0.0, 0.0);
        *dx = [a, b];
    }
    fn events(&self, _: f64, _: &[f64; 2], _: &mut dyn FnMut(f64)) {}
    type Switch = &'static str;
    fn settle(&mut self, _: f64, _: &mut [f64; 2]) -> Option<&'static str> {
        None
    }
    fn admissible(&self, _: &[f64; 2]) -> bool {
        true
    }
    fn scale(&self) -> [f64; 2] {
        [1e5, 1e5]
    }
}

use servo_cylinder::components::valves::pilot_operated::valve::{PilotOperatedValve, X_M, X_P};
use servo_cylinder::components::valves::{Ports, ValveDynamics, ValveModel};

struct Valve {
    v: PilotOperatedValve,
    u: f64,
    ports: Ports,
}

impl HybridSystem<13> for Valve {
    fn rhs(&self, _: f64, x: &[f64; 13], dx: &mut [f64; 13]) {
        self.v.rhs(self.u, &self.ports, x, dx);
    }
    fn events(&self, t: f64, x: &[f64; 13], g: &mut dyn FnMut(f64)) {
        self.v.events(t, self.u, &self.ports, x, g);
    }
    type Switch = &'static str;
    fn settle(&mut self, t: f64, x: &mut [f64; 13]) -> Option<&'static str> {
        self.v.settle(t, self.u, &self.ports, x).then_some("switch")
    }
    fn admissible(&self, x: &[f64; 13]) -> bool {
        self.v.admissible(x)
    }
    fn scale(&self) -> [f64; 13] {
        self.v.scale()
    }
}

/// 10 MPa supply, A and B connected (seed 002's test bench): both work ports at P_s/2.
fn bench_ports() -> Ports {
    Ports {
        p_s: 10e6 + 1e5,
        p_t: 1e5,
        p_a: 5e6 + 1e5,
        p_b: 5e6 + 1e5,
    }
}

/// Timing of a 0 → 90 % → 0 step (seed 002 Fig. 23/24), every 0.1 ms.
#[derive(Debug)]
struct Timing {
    /// Opening: pilot's first motion (0.1 % of its stroke), pilot past Δ2, first main motion
    /// (1 % of stroke), first reaching 95 % of the target.
    pilot_moves: f64,
    pilot_at_delta2: f64,
    open_delay: f64,
    open_95: f64,
    overshoot: f64,
    /// Holding (0.1 s to the closing command): the pilot's mean position as a fraction of its
    /// stroke, and the band the main spool moves in as a fraction of its stroke.
    hold_pilot: f64,
    hold_band: f64,
    /// Closing: first motion back (1 % of stroke), then within 1 % of stroke of the centre.
    close_delay: f64,
    close_1: f64,
}

fn step_timing(v: PilotOperatedValve) -> Timing {
    let t_close = 0.25;
    let mut sys = Valve {
        v,
        u: 0.9,
        ports: bench_ports(),
    };
    let mut x = v.rest(&bench_ports());
    let mut solver = Rosenbrock::new(1e-6);
    solver.h_max = 2.5e-4;
    let mut t = 0.0;
    let (x_max, target) = (v.main.x_max, 0.9 * v.main.x_max);
    let mut tr = Vec::new();
    for k in 1..=5000 {
        if k == 2500 {
            sys.u = 0.0;
        }
        solver
            .integrate(&mut sys, &mut t, &mut x, k as f64 * 1e-4, &mut None)
            .expect("integration");
        tr.push((t, x[X_M], x[X_P]));
    }
    let first = |from: f64, f: &dyn Fn(f64) -> bool| {
        tr.iter()
            .find(|s| s.0 > from && f(s.1))
            .map_or(f64::NAN, |s| s.0 - from)
    };
    let pilot_first =
        |f: &dyn Fn(f64) -> bool| tr.iter().find(|s| f(s.2)).map_or(f64::NAN, |s| s.0);
    let hold: Vec<_> = tr.iter().filter(|s| s.0 > 0.1 && s.0 < t_close).collect();
    let x_hold = tr.iter().find(|s| s.0 >= t_close - 1e-9).unwrap().1;
    Timing {
        pilot_moves: pilot_first(&|xp| xp > 1e-3 * v.pilot.x_max),
        pilot_at_delta2: pilot_first(&|xp| xp > v.pilot.ports.delta2),
        open_delay: first(0.0, &|xm| xm > 0.01 * x_max),
        open_95: first(0.0, &|xm| xm > 0.95 * target),
        overshoot: tr
            .iter()
            .filter(|s| s.0 < t_close)
            .map(|s| s.1)
            .fold(0.0, f64::max)
            / target
            - 1.0,
        hold_pilot: hold.iter().map(|s| s.2).sum::<f64>() / hold.len() as f64 / v.pilot.x_max,
        hold_band: (hold.iter().map(|s| s.1).fold(f64::MIN, f64::max)
            - hold.iter().map(|s| s.1).fold(f64::MAX, f64::min))
            / x_max,
        close_delay: first(t_close, &|xm| xm < x_hold - 0.01 * x_max),
        close_1: first(t_close, &|xm| xm.abs() < 0.01 * x_max),
    }
}

#[test]
fn c45_c46_c47_step_timing_of_the_pilot_operated_valve() {
    // 0 → 90 % at t = 0, back to 0 at 0.25 s; 10 MPa supply, A and B connected.
    let t = step_timing(PilotOperatedValve::default());
    eprintln!("C45–C47: {t:.4?}");
    let within = |got: f64, paper: f64, tol: f64| (got / paper - 1.0).abs() < tol;
    // C45: delay 22 ms = 4 (force build-up) + 16 (pilot through the dead zone) + 2 (pressure
    // rise); response 69 ms (here: 95 % of the target) with a small overshoot; ±20 %.
    assert!(
        within(t.open_delay, 22e-3, 0.2),
        "opening delay {}",
        t.open_delay
    );
    assert!(
        within(t.open_95, 69e-3, 0.2),
        "opening response {}",
        t.open_95
    );
    assert!(
        t.overshoot > -0.01 && t.overshoot < 0.05,
        "overshoot {}",
        t.overshoot
    );
    assert!(
        within(t.pilot_moves, 4e-3, 0.3),
        "pilot starts {}",
        t.pilot_moves
    );
    assert!(within(t.pilot_at_delta2 - t.pilot_moves, 16e-3, 0.2));
    assert!(t.open_delay > t.pilot_at_delta2 && t.open_delay - t.pilot_at_delta2 < 4e-3);
    // C46: closing delay 5 ms, response 53 ms (here: back within 1 % of stroke); ±20 %.
    assert!(
        within(t.close_delay, 5e-3, 0.2),
        "closing delay {}",
        t.close_delay
    );
    assert!(
        within(t.close_1, 53e-3, 0.2),
        "closing response {}",
        t.close_1
    );
    // C47: holding, the pilot sits at ≈ 50 % of its stroke (±5 %), inside the dead zone (here
    // 54 %: the holding current parks it there and it creeps to the P–A edge at 55 %, where it
    // admits chamber A's leakage). The main spool holds still as in the paper: it settles
    // within 0.75 % of its stroke over the window, with no hunt (the integral trims slowly).
    assert!((t.hold_pilot - 0.5).abs() < 0.05, "hold {}", t.hold_pilot);
    assert!(t.hold_band < 0.01, "holding band {}", t.hold_band);
}

#[test]
fn holding_current_balances_the_pilot_springs_in_the_middle_of_the_dead_zone() {
    // flux_for_force inverts (21), also with the higher terms.
    let mut coil = SolenoidFit::default();
    coil.h[1][0] = 50.0;
    coil.h[2][0] = 20.0;
    for f in [0.0, 1.0, 16.0, 60.0] {
        let lambda = coil.flux_for_force(f, 0.0);
        assert!(
            (coil.force(lambda, 0.0) - f).abs() < 1e-9 * f.max(1.0),
            "{f}"
        );
    }
    // The default valve's holding current puts the solenoid force on the springs' at
    // (Δ1 + Δ2)/2 = 1.0 mm.
    let v = PilotOperatedValve::default();
    let coil = v.drive_a.coil;
    let i = v.holding_current();
    let f = coil.force(coil.flux(i, 1.0e-3), 1.0e-3);
    eprintln!("holding current {i:.4} A, force {f:.4} N");
    assert!((f - v.pilot.spring.force(1.0e-3)).abs() < 1e-9);
}
