//! The valve family (issue 3) standalone: datasheet parameterisation, the proportional
//! valve's deadband, the physical solenoid valve (claims C13–C20 of
//! ../shared/reference/seed-models.md §2) and the two-spool EHSV of seed 001 (C26–C31), each
//! driven through the Rosenbrock integrator at fixed port pressures.

use servo_cylinder::components::orifice::Orifice;
use servo_cylinder::components::spool_dynamics::{SpoolDynamics, SpoolMode};
use servo_cylinder::components::spool_valve::SpoolValve;
use servo_cylinder::components::valves::datasheet::{Datasheet, Design};
use servo_cylinder::components::valves::proportional::ProportionalValve;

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
        self.valve
            .settle(self.u, &self.ports, x)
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
    for (f, want_gain, want_phase) in [(ds.f_90, None, -90.0), (ds.f_3db, Some(0.5f64.sqrt()), f64::NAN)] {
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
