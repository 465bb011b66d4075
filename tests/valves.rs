//! The valve family standalone: datasheet parameterisation, the proportional
//! valve's deadband, the physical solenoid valve (claims C13–C20 of
//! docs/model.md, References) and the two-spool EHSV of seed 001 (C26–C31), each
//! driven through the Rosenbrock integrator at fixed port pressures.

use servo_cylinder::components::orifice::Orifice;
use servo_cylinder::components::spool_dynamics::{SpoolDynamics, SpoolMode};
use servo_cylinder::components::spool_valve::SpoolValve;
use servo_cylinder::components::valves::datasheet::{Datasheet, Design};
use servo_cylinder::components::valves::ehsv::{Ehsv, OMEGA, P_A, P_B, THETA, V_A, V_B, X_A, X_B};
use servo_cylinder::components::valves::proportional::ProportionalValve;
use servo_cylinder::components::valves::solenoid_valve::{Drive, SolenoidValve};

use servo_cylinder::components::valves::{Ports, ValveDynamics, ValveModel};
use servo_cylinder::solver::{HybridSystem, Rosenbrock};

/// A valve at fixed port pressures and a command held over each run.
struct Bench<V> {
    valve: V,
    u: f64,
    ports: Ports,
}

impl<const M: usize, V: ValveModel<M>> HybridSystem<M> for Bench<V> {
    fn rhs(&self, _: f64, x: &[f64; M], dx: &mut [f64; M]) {
        self.valve.rhs(self.u, &self.ports, x, dx);
    }
    fn events(&self, t: f64, x: &[f64; M], g: &mut dyn FnMut(f64)) {
        self.valve.events(t, self.u, &self.ports, x, g);
    }
    type Switch = &'static str;
    fn settle(&mut self, t: f64, x: &mut [f64; M]) -> Option<&'static str> {
        self.valve
            .settle(t, self.u, &self.ports, x)
            .then_some("stop")
    }
    fn admissible(&self, x: &[f64; M]) -> bool {
        self.valve.admissible(x)
    }
    fn scale(&self) -> [f64; M] {
        self.valve.scale()
    }
}

/// Integrates a bench and samples it: (t, x) every `dt` up to `t_end`.
struct Run<V, const M: usize> {
    bench: Bench<V>,
    solver: Rosenbrock<M>,
    t: f64,
    x: [f64; M],
}

impl<const M: usize, V: ValveModel<M>> Run<V, M> {
    fn new(valve: V, ports: Ports, rtol: f64) -> Self {
        let x = valve.rest(&ports);
        let mut solver = Rosenbrock::new(rtol);
        solver.h_max = 1e-4;
        Run {
            bench: Bench {
                valve,
                u: 0.0,
                ports,
            },
            solver,
            t: 0.0,
            x,
        }
    }
    fn advance(&mut self, u: f64, t_end: f64) {
        self.bench.u = u;
        self.solver
            .integrate(&mut self.bench, &mut self.t, &mut self.x, t_end, &mut None)
            .expect("integration");
    }
    fn flows(&self) -> servo_cylinder::components::valves::PortFlows {
        self.bench.valve.flows(&self.x, &self.bench.ports)
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

fn oil() -> Orifice {
    Orifice {
        cd: 0.61,
        lambda_crit: 100.0,
        rho: 870.0,
        nu: 4.6e-5,
    }
}

/// The servo model's default valve (modelDescription/variables.txt).
fn default_geometry() -> (SpoolValve, SpoolDynamics) {
    (
        SpoolValve {
            w_a: 0.012,
            w_b: 0.008,
            overlap_pa: 0.0,
            overlap_at: 0.0,
            overlap_pb: 0.0,
            overlap_bt: 0.0,
            c_r: 3e-6,
            orifice: oil(),
        },
        SpoolDynamics {
            omega: 500.0,
            zeta: 0.7,
            x_max: 1e-3,
        },
    )
}

// ---------------------------------------------------------------- 1. datasheet

#[test]
fn datasheet_full_command_flow_follows_the_square_root_of_the_drop() {
    let design = Design {
        x_max: 1e-3,
        width_ratio: 1.0,
        orifice: oil(),
    };
    // Leak-free: exact to the laminar transition (< 1e-6 at full stroke). With the default
    // 1.5 L/min leakage the closed A→T edge takes its clearance flow off q_A, which is part of
    // Q_N at 70 bar but scales less than √Δp (the clearance is partly laminar).
    for (q_leak, tol) in [(0.0, 1e-6), (Datasheet::default().q_leak, 5e-3)] {
        let ds = Datasheet {
            q_leak,
            ..Datasheet::default()
        };
        let (stage, spool) = ds.to_geometry(&design).unwrap();
        let valve = ProportionalValve::new(stage, spool, 0.0, None);
        // A and B short-circuited through a no-load actuator: the valve drop p_S − p_T splits
        // half per land.
        for dp_valve in [20e5, 70e5, 140e5, 210e5] {
            let ports = Ports {
                p_s: dp_valve,
                p_t: 0.0,
                p_a: 0.5 * dp_valve,
                p_b: 0.5 * dp_valve,
            };
            let mut run = Run::new(valve, ports, 1e-8);
            run.advance(1.0, 0.1);
            assert_eq!(run.bench.valve.mode(), SpoolMode::AtMax);
            let expected = ds.q_nom * (dp_valve / ds.dp_nom).sqrt();
            let f = run.flows();
            assert!(
                rel(f.q_a, expected) < tol && rel(-f.q_b, expected) < tol,
                "leak {q_leak}, Δp {dp_valve}: {f:?} vs {expected}"
            );
        }
    }
}

#[test]
fn datasheet_and_geometry_round_trip() {
    // Geometry → datasheet → geometry: the servo model's default valve.
    let (stage, spool) = default_geometry();
    let ds = Datasheet::from_geometry(&stage, &spool, 70e5, 210e5, 15e-3);
    // 0.61·0.012 m·1 mm·√(2·35 bar/870 kg/m³) = 0.0656 L/s ≈ 39 L/min at 70 bar.
    assert!((ds.q_nom * 60_000.0 - 39.4).abs() < 0.1, "{}", ds.q_nom);
    assert!((ds.f_90 - 79.577).abs() < 1e-3);
    let design = Design {
        x_max: spool.x_max,
        width_ratio: stage.w_b / stage.w_a,
        orifice: stage.orifice,
    };
    let (s2, d2) = ds.to_geometry(&design).unwrap();
    for (a, b, what) in [
        (s2.w_a, stage.w_a, "w_A"),
        (s2.w_b, stage.w_b, "w_B"),
        (s2.c_r, stage.c_r, "c_r"),
        (d2.omega, spool.omega, "omega"),
        (d2.zeta, spool.zeta, "zeta"),
    ] {
        assert!(rel(a, b) < 1e-9, "{what}: {a} vs {b}");
    }
    // Datasheet → geometry → datasheet.
    let ds0 = Datasheet::default();
    let (s3, d3) = ds0.to_geometry(&design).unwrap();
    let back = Datasheet::from_geometry(&s3, &d3, ds0.dp_nom, ds0.p_leak, ds0.i_rated);
    for (a, b, what) in [
        (back.q_nom, ds0.q_nom, "Q_N"),
        (back.q_leak, ds0.q_leak, "leakage"),
        (back.f_90, ds0.f_90, "f_90"),
        (back.f_3db, ds0.f_3db, "f_3dB"),
    ] {
        assert!(rel(a, b) < 1e-9, "{what}: {a} vs {b}");
    }
    assert_eq!(ds0.command(7.5e-3), 0.5);
    // A leakage of 1.5 L/min at 210 bar is 2.4 % of the 63 L/min the valve passes at full
    // stroke there: seed 000's "within 2 to 3 % of the maximum flow" (C7).
    let q_max = ds0.q_nom * (210e5 / ds0.dp_nom).sqrt();
    assert!((0.02..0.03).contains(&(ds0.q_leak / q_max)));
}

#[test]
fn datasheet_spool_bandwidth_is_the_simulated_phase_and_gain() {
    // The simulated spool's response to a small sine at f_90 lags 90° and at f_3dB has gain
    // 1/√2 (small amplitude: no stop).
    let ds = Datasheet::default();
    let design = Design {
        x_max: 1e-3,
        width_ratio: 1.0,
        orifice: oil(),
    };
    let (stage, spool) = ds.to_geometry(&design).unwrap();
    let ports = Ports {
        p_s: 70e5,
        p_t: 0.0,
        p_a: 35e5,
        p_b: 35e5,
    };
    for (f, want_gain, want_phase) in [
        (ds.f_90, None, -90.0),
        (ds.f_3db, Some(0.5f64.sqrt()), f64::NAN),
    ] {
        let mut run = Run::new(ProportionalValve::new(stage, spool, 0.0, None), ports, 1e-9);
        let w = 2.0 * std::f64::consts::PI * f;
        let n_per = 400;
        let dt = 1.0 / (f * n_per as f64);
        // 10 periods to settle, then fit x = a sin + b cos over 5 periods (command held per
        // sample: the zero-order hold lags half a sample, corrected below).
        let (mut s_sin, mut s_cos) = (0.0, 0.0);
        for k in 0..(15 * n_per) {
            let t0 = k as f64 * dt;
            run.advance(0.1 * (w * (t0 + 0.5 * dt)).sin(), t0 + dt);
            if k >= 10 * n_per {
                let t = t0 + dt;
                s_sin += run.x[0] * (w * t).sin();
                s_cos += run.x[0] * (w * t).cos();
            }
        }
        let n = (5 * n_per) as f64;
        let (a, b) = (2.0 * s_sin / n, 2.0 * s_cos / n);
        let gain = a.hypot(b) / (0.1 * 1e-3);
        let phase = b.atan2(a).to_degrees();
        if let Some(g) = want_gain {
            assert!((gain - g).abs() < 5e-3, "gain at {f} Hz: {gain}");
        } else {
            assert!((phase - want_phase).abs() < 0.5, "phase at {f} Hz: {phase}");
        }
    }
}

// ---------------------------------------------------------------- 2. proportional valve

/// The default valve with equal widths and clearance `c_r` [m].
fn prop_valve(deadband: f64, compensation: Option<f64>, c_r: f64) -> ProportionalValve {
    let (mut stage, spool) = default_geometry();
    stage.w_b = stage.w_a;
    stage.c_r = c_r;
    ProportionalValve::new(stage, spool, deadband, compensation)
}

/// Steady flow into A (ports A, B held at p_S/2) for the command u.
fn steady_q_a(valve: ProportionalValve, u: f64) -> f64 {
    let ports = Ports {
        p_s: 140e5,
        p_t: 0.0,
        p_a: 70e5,
        p_b: 70e5,
    };
    let mut run = Run::new(valve, ports, 1e-8);
    run.advance(u, 0.05);
    run.flows().q_a
}

#[test]
fn c20_proportional_valve_passes_no_flow_inside_its_deadband() {
    let d = 0.12; // seed 000: 10–15 % of the command
    let q_full = steady_q_a(prop_valve(d, None, 3e-6), 1.0);
    let leak = steady_q_a(prop_valve(d, None, 3e-6), 0.0).abs();
    for u in [-0.11, -0.06, 0.03, 0.08, 0.115] {
        // Inside ±d only the clearance passes: the P→A and A→T leaks differ by ≤ 1e-3 of full
        // flow.
        let q = steady_q_a(prop_valve(d, None, 3e-6), u);
        assert!(q.abs() < 1e-3 * q_full, "u {u}: q {q} vs full {q_full}");
        assert!(q.abs() < 2.0 * leak.max(1e-3 * q_full));
    }
    // Beyond it the flow is linear in the command past the deadband: Q(u) = Q_full (u − d)/(1 − d)
    // (turbulent edges; 1 % for the laminar transition near the edge).
    let q_full0 = steady_q_a(prop_valve(d, None, 0.0), 1.0);
    for u in [0.3, 0.6, 0.9] {
        let q = steady_q_a(prop_valve(d, None, 0.0), u);
        let lin = q_full0 * (u - d) / (1.0 - d);
        assert!(rel(q, lin) < 1e-2, "u {u}: {q} vs {lin}");
        assert!(rel(-steady_q_a(prop_valve(d, None, 0.0), -u), lin) < 1e-2);
    }
    // A servovalve (deadband 0) flows at any command.
    let q_servo = steady_q_a(prop_valve(0.0, None, 0.0), 0.05);
    assert!(rel(q_servo, 0.05 * steady_q_a(prop_valve(0.0, None, 0.0), 1.0)) < 2e-2);
}

#[test]
fn deadband_compensation_restores_a_proportional_characteristic() {
    let (d, eps) = (0.12, 0.01);
    let q_full = steady_q_a(prop_valve(d, Some(eps), 0.0), 1.0);
    for u in [0.05, 0.2, 0.5, 0.8] {
        let q = steady_q_a(prop_valve(d, Some(eps), 0.0), u);
        assert!(rel(q, u * q_full) < 1e-2, "u {u}: {q} vs {}", u * q_full);
    }
    // Inside the continuous band around zero the spool stays inside the overlap.
    assert!(steady_q_a(prop_valve(d, Some(eps), 0.0), 0.5 * eps).abs() < 1e-3 * q_full);
}

// ---------------------------------------------------------------- 3. solenoid valve

const NO_PRESSURE: Ports = Ports {
    p_s: 0.0,
    p_t: 0.0,
    p_a: 0.0,
    p_b: 0.0,
};

/// The default valve with constant-C_d (turbulent) edges and no clearance, as seed 000's
/// flow-force formulas assume.
fn turbulent_solenoid_valve() -> SolenoidValve {
    let mut v = SolenoidValve::default();
    v.stage.orifice.lambda_crit = 1e-9;
    v.stage.c_r = 0.0;
    v
}

#[test]
fn c13_steady_flow_force_is_centring_with_the_seed_magnitudes() {
    let mut v = turbulent_solenoid_valve();
    let (cd, cv, cos_a) = (0.60, 0.98, 69f64.to_radians().cos());
    let w = v.stage.w_a;
    // (2.4b): P→A and B→T metering, each 60 bar; A→T and P→B see no drop.
    let p = Ports {
        p_s: 100e5,
        p_t: 40e5,
        p_a: 40e5,
        p_b: 100e5,
    };
    for c_r in [0.0, 5e-6] {
        v.stage.c_r = c_r;
        for x in [2e-5, 3e-4, 8e-4] {
            let f = v.steady_flow_force(x, &p);
            let seed = 2.0 * cd * cv * w * (x * x + c_r * c_r).sqrt() * (60e5 + 60e5) * cos_a;
            assert!(rel(-f, seed) < 1e-12, "c_r {c_r}, x {x}: {f} vs {seed}");
        }
    }
    // (2.4c): stiffness 2 C_dp C_vp w (P_P − P_T) cos α over the two metering orifices.
    v.stage.c_r = 0.0;
    let k_sf = (v.steady_flow_force(4e-4, &p) - v.steady_flow_force(5e-4, &p)) / 1e-4;
    assert!(rel(k_sf, 2.0 * cd * cv * w * 120e5 * cos_a) < 1e-12);
    // (2.5e): 4-land valve on a single-rod cylinder with a spring load, drops from (2.5d).
    v.stage.w_a = 6e-3;
    let (a1, a2, pp, pt, ks_y) = (3.117e-3, 2.099e-3, 210e5, 1e5, 5000.0);
    let dp = (pp * a1 - pt * a2 - ks_y) / (a1 + a2);
    let p4 = Ports {
        p_s: pp,
        p_t: pt,
        p_a: pp - dp,
        p_b: pt + dp,
    };
    let x = 6e-4;
    let seed = 2.0 * cd * cv * x * (6e-3 + 4e-3) * (pp * a1 - pt * a2 - ks_y) * cos_a / (a1 + a2);
    assert!(rel(-v.steady_flow_force(x, &p4), seed) < 1e-12);
    // Centring for either sign of x (work ports at p_S/2).
    let half = Ports {
        p_s: 100e5,
        p_t: 0.0,
        p_a: 50e5,
        p_b: 50e5,
    };
    for x in [-8e-4, -1e-4, 1e-4, 8e-4] {
        assert!(v.steady_flow_force(x, &half) * x < 0.0);
    }
}

#[test]
fn c14_transient_flow_force_damping_follows_the_damping_lengths() {
    let mut v = turbulent_solenoid_valve();
    let (cd, rho): (f64, f64) = (0.60, 870.0);
    let (wa, wb) = (v.stage.w_a, v.stage.w_b);
    let dp = 50e5;
    let p = Ports {
        p_s: 100e5,
        p_t: 0.0,
        p_a: 50e5,
        p_b: 50e5,
    };
    // (2.7b), equal drops: C_tf = −C_dp (w_A x_pa − w_B x_bt) √(2ρΔp), the force −C_tf ẋ.
    for (x_pa, x_bt) in [(0.01, 0.004), (0.004, 0.01), (0.01, 0.01)] {
        v.flow_force.l_pa = -x_pa;
        v.flow_force.l_bt = x_bt;
        let c_tf = -cd * (wa * x_pa - wb * x_bt) * (2.0 * rho * dp).sqrt();
        let d = v.transient_damping(5e-4, &p);
        assert!(
            (d - c_tf).abs() < 1e-12 * c_tf.abs().max(1.0),
            "{d} vs {c_tf}"
        );
    }
    // (2.7a): a single metering edge with its unmetered port downstream damps negatively
    // (destabilising); swapping the lengths flips the sign; (2.7c) w_A x_pa = w_B x_bt cancels.
    v.flow_force.l_bt = 0.0;
    v.flow_force.l_pa = -0.01;
    assert!(v.transient_damping(5e-4, &p) < 0.0);
    v.flow_force.l_pa = 0.01;
    assert!(v.transient_damping(5e-4, &p) > 0.0);
    assert_eq!(SolenoidValve::default().transient_damping(5e-4, &p), 0.0);
    // A closed edge adds nothing: for x < 0 only A→T and P→B count.
    v.flow_force = SolenoidValve::default().flow_force;
    v.flow_force.l_at = -0.02;
    let c_tf = cd * (-wa * 0.02 + wb * 0.01) * (2.0 * rho * dp).sqrt();
    assert!(rel(v.transient_damping(-5e-4, &p), c_tf) < 1e-12);
}

#[test]
fn c16_bi_solenoid_linearises_settles_and_oscillates_undamped() {
    let v = SolenoidValve {
        b: 0.0,
        ..SolenoidValve::default()
    };
    let s = v.solenoid;
    let i_bias = 0.5;
    let (kf, km) = (s.k_f(i_bias), s.k_m(i_bias));
    // (2.11) against the full law at |x| ≤ 0.01 g0, |i| ≤ 0.01 I: well inside 2 %.
    let mut worst: f64 = 0.0;
    for (fx, fi) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 0.5), (0.3, 1.0)] {
        let (x, i) = (0.01 * fx * s.g0, 0.01 * fi * i_bias);
        let full = v.magnetic_force(i_bias + i, i_bias - i, x);
        // Relative to the size of the terms (they cancel for opposite signs).
        worst = worst.max((full - kf * i - km * x).abs() / (kf * i).hypot(km * x));
    }
    assert!(worst < 2e-2, "linearisation error {worst}");
    assert!(worst < 1e-3, "linearisation error {worst}");
    // (2.12b): x_st = k_f i /(k_s − k_m) with F_e = 0 (no pressure), through the integrator
    // with damping.
    let damped = SolenoidValve {
        b: 60.0,
        ..SolenoidValve::default()
    };
    let u = 0.01;
    let i = u * damped.v_max / s.r_coil;
    let mut run = Run::new(damped, NO_PRESSURE, 1e-9);
    run.advance(u, 0.2);
    let x_lin = kf * i / (damped.k_s - km);
    assert!(rel(run.x[2], x_lin) < 1e-3, "{} vs {x_lin}", run.x[2]);
    assert!(rel(run.x[2], damped.static_position(u, &NO_PRESSURE)) < 1e-6);
    // Undamped free oscillation at ω = √((k_s − k_m)/m_a): currents at their bias, x released
    // from 0.3 % of g0.
    let mut run = Run::new(v, NO_PRESSURE, 1e-10);
    run.x[2] = 1e-5;
    let omega = ((v.k_s - km) / v.mass).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    let dt = period / 400.0;
    let (mut crossings, mut last, mut peak) = (Vec::new(), run.x[2], 0.0f64);
    for k in 1..=(8 * 400) {
        let t_prev = run.t;
        run.advance(0.0, k as f64 * dt);
        let now = run.x[2];
        if last > 0.0 && now <= 0.0 {
            crossings.push(t_prev + dt * last / (last - now));
        }
        if k > 6 * 400 {
            peak = peak.max(now.abs());
        }
        last = now;
    }
    let measured = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    assert!(rel(measured, period) < 1e-4, "{measured} vs {period}");
    assert!(rel(peak, 1e-5) < 1e-2, "amplitude after 6 periods {peak}");
    // k_s < k_m: the centre is unstable, the armature runs into a stop.
    let weak = SolenoidValve {
        k_s: 0.5 * km,
        b: 60.0,
        ..SolenoidValve::default()
    };
    let mut run = Run::new(weak, NO_PRESSURE, 1e-8);
    run.x[2] = 1e-7;
    run.advance(0.0, 0.2);
    assert_eq!(run.bench.valve.mode(), SpoolMode::AtMax);
}

#[test]
fn c17_single_solenoid_pulls_in_at_the_critical_current() {
    let v = SolenoidValve {
        drive: Drive::SingleActive,
        v_max: 24.0,
        x_max: 1.8e-3,
        b: 150.0,
        ..SolenoidValve::default()
    };
    let s = v.solenoid;
    let i_c = s.pull_in_current(v.k_s);
    // At i_c the spring line is tangent to k_sol i²/(g0 − x)² at x = g0/3.
    let x3 = s.g0 / 3.0;
    assert!(rel(s.force(i_c, s.g0 - x3), v.k_s * x3) < 1e-12);
    // Quasi-static voltage ramp (coil τ = 5.8 ms, 40 ms per 0.1 % step): the armature jumps to
    // the stop within 1 % above i_c, from a stable position below g0/3.
    let mut run = Run::new(v, NO_PRESSURE, 1e-8);
    let u_c = i_c * s.r_coil / v.v_max;
    let mut u = 0.9 * u_c;
    run.advance(u, 0.3);
    let jump = loop {
        run.advance(u, run.t + 0.04);
        // The jump starts where the armature passes g0/3 (the two branches' meeting point).
        if run.x[2] > x3 {
            run.advance(u, run.t + 0.2);
            assert_eq!(run.bench.valve.mode(), SpoolMode::AtMax);
            break u;
        }
        // Settled on the stable branch until the stiffness left near i_c makes it slow.
        let x_st = v.static_position(u, &NO_PRESSURE);
        if u < 0.97 * u_c {
            assert!(rel(run.x[2], x_st) < 3e-3, "u {u}: {} vs {x_st}", run.x[2]);
        }
        u += 0.001 * u_c;
        assert!(u < 1.1 * u_c, "no pull-in");
    };
    let i_jump = jump * v.v_max / s.r_coil;
    eprintln!("C17: jump at {i_jump} A, i_c = {i_c} A");
    assert!(
        i_jump >= i_c && rel(i_jump, i_c) < 1e-2,
        "jump at {i_jump} A vs i_c {i_c} A"
    );
}

#[test]
fn c18_coil_current_reaches_63_percent_at_l_over_r() {
    let v = SolenoidValve {
        drive: Drive::SingleActive,
        ..SolenoidValve::default()
    };
    let s = v.solenoid;
    let tau = s.l_coil / s.r_coil;
    let mut run = Run::new(v, NO_PRESSURE, 1e-10);
    run.advance(0.5, tau);
    let i_final = 0.5 * v.v_max / s.r_coil;
    let want = i_final * (1.0 - (-1.0f64).exp());
    assert!(rel(run.x[0], want) < 1e-6, "{} vs {want}", run.x[0]);
    assert_eq!(run.x[1], 0.0);
    run.advance(0.5, 20.0 * tau);
    assert!(rel(run.x[0], i_final) < 1e-6);
}

#[test]
fn c19_static_flow_gain_of_the_solenoid_chain() {
    // Work ports at p_S/2: both metering lands drop p_S/2. The step response settles on the
    // static solution, whose flow is the linear gain (2.13b) within 2 %; the gain falls as the
    // drop rises (K_sf ∝ Δp), so Q is not ∝ √Δp.
    let v = turbulent_solenoid_valve();
    let u = 0.05;
    let mut last_gain = f64::INFINITY;
    for p_s in [40e5, 70e5, 140e5] {
        let p = Ports {
            p_s,
            p_t: 0.0,
            p_a: 0.5 * p_s,
            p_b: 0.5 * p_s,
        };
        let mut run = Run::new(v, p, 1e-9);
        run.advance(u, 0.3);
        let x_static = v.static_position(u, &p);
        assert!(rel(run.x[2], x_static) < 1e-6, "{} vs {x_static}", run.x[2]);
        let dp = 0.5 * p_s;
        let q = run.flows().q_a;
        let q_lin = v.linear_flow_gain(dp).unwrap() * u * v.v_max * dp.sqrt();
        assert!(rel(q, q_lin) < 2e-2, "p_S {p_s}: {q} vs (2.13b) {q_lin}");
        let gain = q / dp.sqrt();
        assert!(gain < last_gain);
        last_gain = gain;
    }
}

// ---------------------------------------------------------------- 4. two-spool EHSV

const P_S: f64 = 75e5; // seed 001

/// Work ports at P_s/2 (a centred, unloaded symmetric actuator; P_t = 0).
fn ehsv_ports() -> Ports {
    Ports {
        p_s: P_S,
        p_t: 0.0,
        p_a: 0.5 * P_S,
        p_b: 0.5 * P_S,
    }
}

/// The default EHSV with constant-coefficient edges and no clearance (the seed's formulas).
fn turbulent_ehsv() -> Ehsv {
    let mut v = Ehsv::default();
    v.pilot.orifice.lambda_crit = 1e-9;
    v.stage.orifice.lambda_crit = 1e-9;
    v.stage.c_r = 0.0;
    v
}

/// Steady state of the EHSV at command u on `ports` (40 ms: ten spool-loop time constants).
fn ehsv_steady(valve: Ehsv, ports: Ports, u: f64) -> Run<Ehsv, 8> {
    let mut run = Run::new(valve, ports, 1e-9);
    run.advance(u, 0.08);
    let before = run.x;
    run.advance(u, 0.1);
    for i in [THETA, P_A, P_B, X_A, X_B] {
        let sc = run.bench.valve.scale()[i];
        assert!(
            (run.x[i] - before[i]).abs() < 1e-7 * sc.max(run.x[i].abs()),
            "state {i} not steady"
        );
    }
    run
}

#[test]
fn c26_pilot_null_pressure() {
    let v = turbulent_ehsv();
    let run = ehsv_steady(v, ehsv_ports(), 0.0);
    let p0 = v.pilot.null_pressure_formula(P_S);
    // The default restrictors put the null at P_s/2 (d_o² = 4 d_n x_f0).
    assert!((p0 - 0.5 * P_S).abs() < 1e-9 * P_S);
    for i in [P_A, P_B] {
        assert!((run.x[i] - p0).abs() < 1e-4 * P_S, "{} vs {p0}", run.x[i]);
    }
    // Another restrictor: the formula still holds (P_ao = P_s/[1 + (4 d_n x_f0/d_o²)²]).
    let mut v2 = v;
    v2.pilot.d_o = 0.35e-3;
    let run = ehsv_steady(v2, ehsv_ports(), 0.0);
    let p0 = v2.pilot.null_pressure_formula(P_S);
    assert!((run.x[P_A] - p0).abs() < 1e-4 * P_S && (run.x[P_B] - p0).abs() < 1e-4 * P_S);
    assert!(p0 > 0.6 * P_S);
}

#[test]
fn c27_sign_chain_from_current_to_load_flows() {
    for u in [1.0, -1.0] {
        let run = ehsv_steady(Ehsv::default(), ehsv_ports(), u);
        let x = run.x;
        let f = run.flows();
        // Δi > 0 ⇒ θ > 0 ⇒ P_a > P_b ⇒ x_a, x_b > 0 ⇒ P→A (q_A > 0) and B→T (q_B < 0).
        for v in [x[THETA], x[P_A] - x[P_B], x[X_A], x[X_B], f.q_a, -f.q_b] {
            assert!(v * u > 0.0, "u {u}: {x:?} {f:?}");
        }
        // P_a − P_b restores the flapper: its torque opposes θ.
        let t_f = run.bench.valve.nozzle_torque(x[THETA], x[P_A], x[P_B]);
        assert!(t_f * x[THETA] > 0.0);
    }
}

#[test]
fn c28_spool_equilibrium() {
    // Flow forces off: x = a_s (P_a − P_b)/(2 k_s) exactly.
    let mut v = turbulent_ehsv();
    v.spool.c_vel = 0.0;
    v.spool.l_s = 0.0;
    let s = v.spool;
    let run = ehsv_steady(v, ehsv_ports(), 0.7);
    let x_eq = s.a_s * (run.x[P_A] - run.x[P_B]) / (2.0 * s.k_s);
    for i in [X_A, X_B] {
        assert!(rel(run.x[i], x_eq) < 1e-4, "{} vs {x_eq}", run.x[i]);
    }
    // With the steady flow force: K_f = 2 C_q C_v cos θ_f w ΔP of the open edge (P_s − P_L1
    // for spool A, P_L2 − P_t for spool B: pitfall 27). Unequal port pressures separate the
    // spools.
    let v = turbulent_ehsv();
    let ports = Ports {
        p_s: P_S,
        p_t: 0.0,
        p_a: 0.4 * P_S,
        p_b: 0.3 * P_S,
    };
    let run = ehsv_steady(v, ports, 0.7);
    let k_f = |dp: f64| 2.0 * 0.61 * 0.98 * 69f64.to_radians().cos() * v.stage.w_a * dp;
    let dp = run.x[P_A] - run.x[P_B];
    let x_a = v.spool.a_s * dp / (2.0 * v.spool.k_s + k_f(P_S - ports.p_a));
    let x_b = v.spool.a_s * dp / (2.0 * v.spool.k_s + k_f(ports.p_b));
    assert!(rel(run.x[X_A], x_a) < 1e-4, "{} vs {x_a}", run.x[X_A]);
    assert!(rel(run.x[X_B], x_b) < 1e-4, "{} vs {x_b}", run.x[X_B]);
    assert!(run.x[X_A] < run.x[X_B]);
}

#[test]
fn c29_armature_equilibrium() {
    let v = Ehsv::default();
    let run = ehsv_steady(v, ehsv_ports(), 1.0);
    let (m, pl) = (v.motor, v.pilot);
    let (theta, pa, pb) = (run.x[THETA], run.x[P_A], run.x[P_B]);
    let c = 4.0 * std::f64::consts::PI * 0.61f64.powi(2);
    let x_f = m.r * theta;
    // K_i Δi = (K_a − K_m) θ + r[(P_a − P_b)(a_n + 4πC_qn²(x_f0² + x_f²)) − 8πC_qn² x_f0 x_f
    // (P_a + P_b − 2P_c)]: (3.5) with the unexpanded nozzle forces (pitfall 25).
    let lhs = m.k_i * m.i_rated;
    let hydraulic = m.r
        * ((pa - pb) * (pl.a_n() + c * (pl.x_f0.powi(2) + x_f * x_f))
            - 2.0 * c * pl.x_f0 * x_f * (pa + pb - 2.0 * pl.p_c));
    let rhs = (m.k_a - m.k_m) * theta + hydraulic;
    assert!(rel(rhs, lhs) < 1e-4, "{rhs} vs {lhs}");
    // The printed (3.5) carries (P_a − P_b) in the last term, so it misses the null negative
    // stiffness 8πC_qn² x_f0 r² (P_a + P_b) θ: 3.7 % of the torque at rated current here.
    let printed = (m.k_a - m.k_m) * theta
        + (pa - pb) * m.r * (pl.a_n() + c * pl.x_f0.powi(2) - 2.0 * c * pl.x_f0 * m.r * theta);
    let miss = rel(printed, lhs);
    eprintln!("C29: printed (3.5) off by {miss:.3}");
    assert!(miss > 1e-2);
    // K_a > K_m: the armature alone is stable.
    assert!(m.k_a > m.k_m);
}

/// The EHSV on a double-rod cylinder (area A, chamber volumes V) with a mass-damper-spring
/// load: states 0–7 the valve's, 8–9 chamber pressures, 10 position, 11 velocity.
struct EhsvLoad {
    valve: Ehsv,
    u: f64,
    area: f64,
    volume: f64,
    beta: f64,
    mass: f64,
    damping: f64,
    k: f64,
}

impl EhsvLoad {
    fn ports(&self, x: &[f64; 12]) -> Ports {
        Ports {
            p_s: P_S,
            p_t: 0.0,
            p_a: x[8],
            p_b: x[9],
        }
    }
    fn split(x: &[f64; 12]) -> [f64; 8] {
        std::array::from_fn(|i| x[i])
    }
}

impl HybridSystem<12> for EhsvLoad {
    fn rhs(&self, _: f64, x: &[f64; 12], dx: &mut [f64; 12]) {
        let ports = self.ports(x);
        let xv = Self::split(x);
        let mut dv = [0.0; 8];
        self.valve.rhs(self.u, &ports, &xv, &mut dv);
        dx[..8].copy_from_slice(&dv);
        let f = self.valve.flows(&xv, &ports);
        // (3.11)–(3.13): the piston displaces A ẏ out of B into A.
        dx[8] = self.beta / self.volume * (f.q_a - self.area * x[11]);
        dx[9] = self.beta / self.volume * (f.q_b + self.area * x[11]);
        dx[10] = x[11];
        dx[11] = (self.area * (x[8] - x[9]) - self.damping * x[11] - self.k * x[10]) / self.mass;
    }
    fn events(&self, t: f64, x: &[f64; 12], g: &mut dyn FnMut(f64)) {
        self.valve
            .events(t, self.u, &self.ports(x), &Self::split(x), g);
    }
    type Switch = &'static str;
    fn settle(&mut self, t: f64, x: &mut [f64; 12]) -> Option<&'static str> {
        let ports = self.ports(x);
        let mut xv = Self::split(x);
        let changed = self.valve.settle(t, self.u, &ports, &mut xv);
        x[..8].copy_from_slice(&xv);
        changed.then_some("stop")
    }
    fn admissible(&self, x: &[f64; 12]) -> bool {
        self.valve.admissible(&Self::split(x))
    }
    fn scale(&self) -> [f64; 12] {
        let s = self.valve.scale();
        [
            s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], 1e5, 1e5, 1e-3, 1e-2,
        ]
    }
}

/// Runs the loaded EHSV from rest (ports at P_s/2) with command u, sampling every ms.
fn ehsv_load_run(load: EhsvLoad, t_end: f64, mut sample: impl FnMut(f64, &[f64; 12])) -> [f64; 12] {
    let mut sys = load;
    let rest = sys.valve.rest(&ehsv_ports());
    let mut x = [0.0; 12];
    x[..8].copy_from_slice(&rest);
    (x[8], x[9]) = (0.5 * P_S, 0.5 * P_S);
    let mut solver = Rosenbrock::new(1e-9);
    solver.h_max = 1e-4;
    let mut t = 0.0;
    let n = (t_end / 1e-3).round() as usize;
    for k in 1..=n {
        solver
            .integrate(&mut sys, &mut t, &mut x, k as f64 * 1e-3, &mut None)
            .expect("integration");
        sample(t, &x);
    }
    x
}

fn load(valve: Ehsv, u: f64, mass: f64, damping: f64, k: f64) -> EhsvLoad {
    EhsvLoad {
        valve,
        u,
        area: 1e-3,
        volume: 2e-4,
        beta: 1e9,
        mass,
        damping,
        k,
    }
}

#[test]
fn c30_load_flow() {
    let v = turbulent_ehsv();
    let (cq, w, rho) = (0.61, v.stage.w_a, 870.0);
    // Unloaded symmetric actuator (P_L1 = P_L2 = P_s/2): Q_L = C_q w x √(P_s/ρ) per spool,
    // linear in x (Fig. M5).
    let mut x = v.rest(&ehsv_ports());
    for xs in [1e-4, 2e-4, 4e-4] {
        (x[X_A], x[X_B]) = (xs, xs);
        let f = v.flows(&x, &ehsv_ports());
        let q = cq * w * xs * (P_S / rho).sqrt();
        assert!(rel(f.q_a, q) < 1e-9 && rel(-f.q_b, q) < 1e-9);
    }
    // Blocked load (piston held): P_L → P_s for x > 0 (no leakage at c_r = 0).
    let blocked = load(v, 0.5, 1e12, 0.0, 0.0);
    let end = ehsv_load_run(blocked, 0.2, |_, _| {});
    let p_l = end[8] - end[9];
    assert!((p_l - P_S).abs() < 1e-3 * P_S, "P_L {p_l}");
    // Mass + damper (K = 0): steady velocity with A P_L = B ẏ and C_q w x √((P_s − P_L)/ρ) = A ẏ.
    let (area, b) = (1e-3, 2e5);
    let end = ehsv_load_run(load(v, 0.5, 1000.0, b, 0.0), 0.6, |_, _| {});
    let (vel, p_l) = (end[11], end[8] - end[9]);
    assert!(
        rel(area * p_l, b * vel) < 1e-3,
        "A P_L {} vs B v {}",
        area * p_l,
        b * vel
    );
    let q = cq * w * end[X_A] * ((P_S - p_l) / rho).sqrt();
    assert!(rel(q, area * vel) < 1e-3, "{q} vs {}", area * vel);
    // With a spring the load flow returns to 0.
    let end = ehsv_load_run(load(v, 0.5, 1000.0, b, 2e6), 1.5, |_, _| {});
    assert!(end[11].abs() < 1e-4 * vel, "v {}", end[11]);
}

/// ∂f/∂x of the EHSV's rhs at x0 by central differences, and ∂f/∂Δi.
fn ehsv_jacobian(v: &Ehsv, ports: &Ports, x0: &[f64; 8]) -> ([[f64; 8]; 8], [f64; 8]) {
    let sc = v.scale();
    let mut jac = [[0.0; 8]; 8];
    let f = |x: &[f64; 8], u: f64| {
        let mut dx = [0.0; 8];
        v.rhs(u, ports, x, &mut dx);
        dx
    };
    for j in 0..8 {
        let d = 1e-5 * sc[j];
        let (mut xp, mut xm) = (*x0, *x0);
        xp[j] += d;
        xm[j] -= d;
        let (fp, fm) = (f(&xp, 0.0), f(&xm, 0.0));
        for i in 0..8 {
            jac[i][j] = (fp[i] - fm[i]) / (2.0 * d);
        }
    }
    let du = 1e-4;
    let (fp, fm) = (f(x0, du), f(x0, -du));
    let b = std::array::from_fn(|i| (fp[i] - fm[i]) / (2.0 * du * v.motor.i_rated));
    (jac, b)
}

/// The linearised EHSV (4.1)–(4.5): ẋ = J (x − x0) + b Δi.
struct LinearEhsv {
    jac: [[f64; 8]; 8],
    b: [f64; 8],
    x0: [f64; 8],
    di: f64,
    scale: [f64; 8],
}

impl HybridSystem<8> for LinearEhsv {
    fn rhs(&self, _: f64, x: &[f64; 8], dx: &mut [f64; 8]) {
        for ((d, row), b) in dx.iter_mut().zip(&self.jac).zip(&self.b) {
            let lin: f64 = row
                .iter()
                .zip(x)
                .zip(&self.x0)
                .map(|((a, x), x0)| a * (x - x0))
                .sum();
            *d = b * self.di + lin;
        }
    }
    fn events(&self, _: f64, _: &[f64; 8], _: &mut dyn FnMut(f64)) {}
    type Switch = &'static str;
    fn settle(&mut self, _: f64, _: &mut [f64; 8]) -> Option<&'static str> {
        None
    }
    fn admissible(&self, _: &[f64; 8]) -> bool {
        true
    }
    fn scale(&self) -> [f64; 8] {
        self.scale
    }
}

#[test]
fn c31_linearised_model_coefficients_and_small_step() {
    let mut v = turbulent_ehsv();
    v.spool.l_s = 0.0;
    let ports = ehsv_ports();
    let x0 = v.rest(&ports);
    let (jac, b) = ehsv_jacobian(&v, &ports, &x0);
    let (m, pl, s) = (v.motor, v.pilot, v.spool);
    let (cq, rho, pao) = (0.61f64, 870.0f64, x0[P_A]);
    let pi = std::f64::consts::PI;
    // The derived coefficients of seed-models.md §1.2 (C1 with the null negative stiffness).
    let c1 = (m.k_a - m.k_m - 16.0 * pi * cq * cq * pl.x_f0 * m.r * m.r * pao) / m.j_a;
    let c3 = m.r * (pl.a_n() + 4.0 * pi * cq * cq * pl.x_f0.powi(2)) / m.j_a;
    let c6 = pl.beta * cq * pi * pl.d_n * m.r * (2.0 * pao / rho).sqrt() / pl.v_a;
    let c7 = pl.beta / pl.v_a
        * (cq * pl.a_o() / (2.0 * rho * (P_S - pao)).sqrt()
            + cq * pi * pl.d_n * pl.x_f0 / (2.0 * rho * pao).sqrt());
    let c8 = pl.beta * s.a_s / pl.v_a;
    let k_flow = 2.0 * cq * 0.98 * 69f64.to_radians().cos() * v.stage.w_a * (P_S - ports.p_a);
    let checks = [
        ("C1", -jac[OMEGA][THETA], c1),
        ("C2", -jac[OMEGA][OMEGA], m.b_a / m.j_a),
        ("C3", -jac[OMEGA][P_A], c3),
        ("C4", jac[OMEGA][P_B], c3),
        ("C5", b[OMEGA], m.k_i / m.j_a),
        ("C6", jac[P_A][THETA], c6),
        ("C7", -jac[P_A][P_A], c7),
        ("C8", -jac[P_A][V_A], c8),
        ("C9", -jac[P_A][V_B], c8),
        ("C10", -jac[P_B][THETA], c6),
        ("C11", -jac[P_B][P_B], c7),
        ("C12", jac[P_B][V_A], c8),
        ("C13", jac[P_B][V_B], c8),
        ("C14", jac[V_A][P_A], s.a_s / s.m_s),
        ("C15", -jac[V_A][P_B], s.a_s / s.m_s),
        ("C16", -jac[V_A][X_A], (2.0 * s.k_s + k_flow) / s.m_s),
        ("C17", -jac[V_A][V_A], s.b_s / s.m_s),
        ("C18", jac[V_B][P_A], s.a_s / s.m_s),
        ("C19", -jac[V_B][P_B], s.a_s / s.m_s),
        ("C20", -jac[V_B][X_B], (2.0 * s.k_s + k_flow) / s.m_s),
        ("C21", -jac[V_B][V_B], s.b_s / s.m_s),
    ];
    for (name, got, want) in checks {
        assert!(want > 0.0, "{name} {want}");
        assert!(
            rel(got, want) < 1e-5,
            "{name}: Jacobian {got} vs formula {want}"
        );
    }
    // A 1 % rated-current step: the nonlinear and linear responses agree within 2 %.
    let di = 0.01 * m.i_rated;
    let mut lin = LinearEhsv {
        jac,
        b,
        x0,
        di,
        scale: v.scale(),
    };
    let mut nl = Run::new(v, ports, 1e-10);
    let (mut xl, mut tl) = (x0, 0.0);
    let mut solver = Rosenbrock::new(1e-10);
    solver.h_max = 1e-4;
    let mut worst: f64 = 0.0;
    let mut samples = Vec::new();
    for k in 1..=60 {
        let t = k as f64 * 1e-3;
        nl.advance(0.01, t);
        solver
            .integrate(&mut lin, &mut tl, &mut xl, t, &mut None)
            .unwrap();
        samples.push((nl.x[X_A], xl[X_A]));
    }
    let final_lin = samples.last().unwrap().1;
    for (a, l) in samples {
        worst = worst.max((a - l).abs() / final_lin);
    }
    eprintln!("C31: worst |x_a nonlinear − linear| = {worst:.2e} of the final x_a");
    assert!(worst < 2e-2);
}

#[test]
fn c33_step_response_spool_settles_actuator_ramps() {
    // 3 mA step at fixed port pressures (seed 001 Figs. M2, M3): the spool rises without
    // overshoot and settles in ~10 ms; the flapper stays clear of the nozzles.
    let v = Ehsv::default();
    let mut run = Run::new(v, ehsv_ports(), 1e-9);
    let mut trace = Vec::new();
    for k in 1..=100 {
        run.advance(1.0, k as f64 * 1e-3);
        trace.push((run.t, run.x[X_A], run.x[THETA].abs()));
    }
    let x_final = run.x[X_A];
    let peak = trace.iter().map(|s| s.1).fold(f64::MIN, f64::max);
    let theta_peak = trace.iter().map(|s| s.2).fold(0.0, f64::max);
    let t90 = trace.iter().find(|s| s.1 > 0.9 * x_final).unwrap().0;
    let flapper = theta_peak * v.motor.r / v.pilot.x_f0;
    eprintln!(
        "C33: x_a final {x_final:.4e} m, peak/final {:.5}, t90 {t90:.3} s, flapper peak {flapper:.3} of x_f0",
        peak / x_final
    );
    assert!(
        peak <= 1.001 * x_final,
        "spool overshoot {}",
        peak / x_final
    );
    assert!(t90 < 0.02 && flapper < 0.9);
    // On a 1000 kg mass load (Fig. M4) the actuator ramps: after the oil-column transient the
    // mean speed over successive 50 ms windows is constant.
    let mut speeds = Vec::new();
    ehsv_load_run(load(v, 1.0, 1000.0, 0.0, 0.0), 0.4, |_, x| {
        speeds.push(x[11])
    });
    let mean = |r: std::ops::Range<usize>| speeds[r.clone()].iter().sum::<f64>() / r.len() as f64;
    let (v1, v2) = (mean(300..350), mean(350..400));
    eprintln!("C33: actuator speed {v1:.4} → {v2:.4} m/s");
    assert!(v2 > 0.0 && rel(v1, v2) < 1e-2, "{v1} vs {v2}");
}

#[test]
fn solenoid_valve_large_steps_settle_statically_or_rest_on_a_stop() {
    // Work ports at p_S/2, 100 bar supply: a half command (differential current I/2) settles on
    // the nonlinear static solution, x ≈ 0.48 x_max, where the flow of (2.13b) is 18 % off.
    let v = SolenoidValve::default();
    let p = Ports {
        p_s: 100e5,
        p_t: 0.0,
        p_a: 50e5,
        p_b: 50e5,
    };
    let mut run = Run::new(v, p, 1e-9);
    run.advance(0.5, 0.3);
    let x_st = v.static_position(0.5, &p);
    assert!(rel(run.x[2], x_st) < 1e-6, "{} vs {x_st}", run.x[2]);
    assert_eq!(run.bench.valve.mode(), SpoolMode::Free);
    let q_lin = v.linear_flow_gain(50e5).unwrap() * 0.5 * v.v_max * 50e5f64.sqrt();
    let off = rel(run.flows().q_a, q_lin);
    eprintln!(
        "x = {:.3} x_max; (2.13b) off by {off:.3}",
        run.x[2] / v.x_max
    );
    assert!(off > 0.1);
    // Full command without pressure: the spool rests on the stop, leaves it when the command
    // falls, and reaches the other stop on a full negative command.
    let mut run = Run::new(v, NO_PRESSURE, 1e-9);
    run.advance(1.0, 0.2);
    assert_eq!(run.bench.valve.mode(), SpoolMode::AtMax);
    assert_eq!((run.x[2], run.x[3]), (v.x_max, 0.0));
    run.advance(0.0, 0.5);
    assert_eq!(run.bench.valve.mode(), SpoolMode::Free);
    assert!(run.x[2].abs() < 1e-6 * v.x_max);
    run.advance(-1.0, 0.7);
    assert_eq!(run.bench.valve.mode(), SpoolMode::AtMin);
}

// ---------------------------------------------------------------- the common shape

/// At rest with zero command on a centred bridge every member is in equilibrium, consistent
/// with its mode, and passes no net flow into A or B (leakage only through P→T).
fn rests_in_equilibrium<const M: usize, V: ValveModel<M>>(v: V, ports: Ports, name: &str) {
    let x = v.rest(&ports);
    let mut dx = [0.0; M];
    v.rhs(0.0, &ports, &x, &mut dx);
    let scale = v.scale();
    for (i, (d, s)) in dx.iter().zip(scale).enumerate() {
        // At most 1e-6 of the state's scale per millisecond.
        assert!(d.abs() < 1e-3 * s, "{name}: state {i} rate {d}");
    }
    let mut worst = f64::NEG_INFINITY;
    v.events(0.0, 0.0, &ports, &x, &mut |g| worst = worst.max(g));
    assert!(worst <= 0.0, "{name}: event {worst} at rest");
    let f = v.flows(&x, &ports);
    assert!(f.q_a.abs() < 1e-12 && f.q_b.abs() < 1e-12, "{name}: {f:?}");
    assert!(v.admissible(&x));
}

#[test]
fn every_valve_rests_in_equilibrium_with_zero_command() {
    let bridge = |p_s: f64, p_t: f64| Ports {
        p_s,
        p_t,
        p_a: 0.5 * (p_s + p_t),
        p_b: 0.5 * (p_s + p_t),
    };
    rests_in_equilibrium(
        prop_valve(0.0, None, 3e-6),
        bridge(210e5, 1e5),
        "servovalve",
    );
    rests_in_equilibrium(
        prop_valve(0.12, Some(0.01), 3e-6),
        bridge(210e5, 1e5),
        "proportional",
    );
    rests_in_equilibrium(
        SolenoidValve::default(),
        bridge(100e5, 1e5),
        "solenoid valve",
    );
    rests_in_equilibrium(Ehsv::default(), bridge(P_S, 0.0), "EHSV");
    rests_in_equilibrium(
        servo_cylinder::components::valves::pilot_operated::valve::PilotOperatedValve::default(),
        bridge(100e5, 1e5),
        "pilot-operated valve",
    );
}
