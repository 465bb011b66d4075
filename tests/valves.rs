//! The valve family (issue 3) standalone: datasheet parameterisation, the proportional
//! valve's deadband, the physical solenoid valve (claims C13–C20 of
//! ../shared/reference/seed-models.md §2) and the two-spool EHSV of seed 001 (C26–C31), each
//! driven through the Rosenbrock integrator at fixed port pressures.

use servo_cylinder::components::orifice::Orifice;
use servo_cylinder::components::spool_dynamics::{SpoolDynamics, SpoolMode};
use servo_cylinder::components::spool_valve::SpoolValve;
use servo_cylinder::components::valves::datasheet::{Datasheet, Design};
use servo_cylinder::components::valves::proportional::ProportionalValve;
use servo_cylinder::components::valves::solenoid_valve::{Drive, SolenoidValve};

use servo_cylinder::components::valves::{Ports, ValveModel};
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
    fn events(&self, _: f64, x: &[f64; M], g: &mut dyn FnMut(f64)) {
        self.valve.events(self.u, &self.ports, x, g);
    }
    type Switch = &'static str;
    fn settle(&mut self, _: f64, x: &mut [f64; M]) -> Option<&'static str> {
        self.valve.settle(self.u, &self.ports, x).then_some("stop")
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
