//! Supply (pump, relief valve) and position control (feedforward + PID, PI spool), checked
//! against the seed's claims C21, C22, C24 (seed-models.md §2) through the integrator.

mod common;
use common::Sim;

const FIXED_PUMP: i32 = 2;
const COMPENSATED_PUMP: i32 = 3;
const PID_FEEDFORWARD: i32 = 2;
const PI_SPOOL: i32 = 3;

#[test]
fn c24_fixed_pump_supply_sags_under_demand_recovers_and_balances_flows() {
    // 75 L/min pump into 1 L; relief cracks at 22 MPa and passes the pump flow at +1 MPa. A
    // wide valve (w_A = 0.03 m) wants more than the pump delivers while the piston runs.
    let (q_nom, p_crack, k) = (50e-6 * 25.0, 22e6, 1.25e-9);
    let (v_s, beta) = (1e-3, 1e9);
    let mut s = Sim::with_modes(
        &[("supply.model", FIXED_PUMP)],
        &[
            ("u", 0.0),
            ("F_ext", 0.0),
            ("valve.w_A", 0.03),
            ("valve.w_B", 0.02),
            ("valve.c_r", 0.0),
            ("cylinder.y_start", 0.0),
            ("cylinder.stroke", 0.5),
            ("pump.C_leak", 0.0),
            ("fluid.air_fraction", 1e-9),
            ("fluid.beta", beta),
        ],
        1e-8,
    );
    // Pressurise with the valve closed: all the pump flow goes over the relief valve.
    s.run(0.3, 1e-3, |_| {});
    let p_idle = s.get("p_supply");
    assert!(
        (p_idle - (p_crack + q_nom / k)).abs() < 1e-4 * p_idle,
        "idle {p_idle}"
    );
    assert!((s.get("q_relief") - q_nom).abs() < 1e-6 * q_nom);
    // Full opening: the supply sags below cracking while the piston runs.
    s.set("u", 1.0);
    let (mut p_min, mut max_residual) = (f64::INFINITY, 0.0f64);
    let h = 1e-4;
    let mut prev = (
        s.get("p_supply"),
        s.get("q_pump") - s.get("q_relief") - s.get("q_P"),
    );
    s.run(0.5, h, |s| {
        let p = s.get("p_supply");
        let net = s.get("q_pump") - s.get("q_relief") - s.get("q_P");
        p_min = p_min.min(p);
        // Flow balance of the supply volume: V/β dp/dt = Q_pump − Q_relief − Q_P (trapezoid).
        let stored = v_s / beta * (p - prev.0) / h;
        max_residual = max_residual.max((stored - 0.5 * (net + prev.1)).abs());
        prev = (p, net);
    });
    assert!(p_min < 0.8 * p_crack, "no sag: min {p_min}");
    // The poppet's lagged opening decays to nothing once the pressure is below cracking.
    assert!(
        s.get("q_relief") < 1e-9 * q_nom && s.get("v") > 0.0,
        "relief shut while the demand exceeds the pump"
    );
    assert!(
        max_residual < 2e-3 * q_nom,
        "flow balance residual {max_residual} m³/s"
    );
    eprintln!(
        "C24: supply sags to {p_min:.4e} Pa, max flow-balance residual {max_residual:.3e} m³/s"
    );
    // Steady running: the pump flow goes to the valve; then the stop: pressure recovers.
    assert!((s.get("q_pump") - s.get("q_P")).abs() < 1e-4 * q_nom);
    s.run(2.5, 1e-3, |_| {});
    assert_eq!(s.get("y"), 0.5, "at the extended stop");
    assert!(
        (s.get("p_supply") - p_idle).abs() < 1e-3 * p_idle,
        "recovered to {}",
        s.get("p_supply")
    );
    // Hydraulic power drawn = (p_supply − p_T) q_pump.
    assert!(
        (s.get("P_hyd") - (s.get("p_supply") - 1e5) * s.get("q_pump")).abs()
            < 1e-9 * s.get("P_hyd")
    );
}

#[test]
fn compensated_pump_destrokes_between_cut_in_and_cut_off() {
    // Dead-headed (valve closed): the compensator settles where pump flow = leakage, between
    // cut-in and cut-off, and the relief valve (set above cut-off) stays shut.
    let (c_leak, d_n) = (1e-12, 50e-6 * 25.0);
    let mut s = Sim::with_modes(
        &[("supply.model", COMPENSATED_PUMP)],
        &[
            ("u", 0.0),
            ("valve.c_r", 0.0),
            ("pump.C_leak", c_leak),
            ("fluid.air_fraction", 1e-9),
        ],
        1e-8,
    );
    s.run(2.0, 1e-3, |_| {});
    let p = s.get("p_supply");
    // Steady: ε D n = C_leak (p − p_T) with ε = (p_cut_off − p)/(p_cut_off − p_cut_in).
    let (cut_in, cut_off) = (20e6, 21e6);
    let eps = (cut_off - p) / (cut_off - cut_in);
    assert!(p > cut_in && p < cut_off, "{p}");
    assert!(
        (eps * d_n - c_leak * (p - 1e5)).abs() < 1e-6 * d_n,
        "stroke {eps}"
    );
    assert!(s.get("q_pump").abs() < 0.05 * d_n && s.get("q_relief") == 0.0);
}

/// Plant and feedforward model matched (pure Coulomb friction F0, fully turbulent edges, no
/// leakage), a near-ideal critically damped spool (its lag 2/ω would leave ~v_d·2/ω of
/// error): only compressibility is left unmodelled.
fn matched(beta: f64) -> Vec<(&'static str, f64)> {
    vec![
        ("F_ext", 0.0),
        ("valve.c_r", 0.0),
        ("valve.lambda_crit", 1e-9),
        ("valve.omega", 1e6),
        ("valve.zeta", 1.0),
        ("cylinder.C_leak", 0.0),
        ("cylinder.y_start", 0.1),
        ("cylinder.p_A_start", 6e6),
        ("cylinder.p_B_start", 8.9e6),
        ("friction.F_s", 300.0),
        ("friction.F_c", 300.0),
        ("control.ff_F0", 300.0),
        ("fluid.beta", beta),
        ("fluid.air_fraction", 1e-12),
        ("y_ref", 0.2),
        ("control.omega_ref", 10.0),
    ]
}

#[test]
fn c21_feedforward_alone_tracks_with_an_error_that_shrinks_as_the_fluid_stiffens() {
    let mut errors = Vec::new();
    for beta in [1e9, 1e10, 1e11] {
        let mut vals = matched(beta);
        vals.extend_from_slice(&[
            ("control.kp", 0.0),
            ("control.ki", 0.0),
            ("control.kd", 0.0),
        ]);
        let mut s = Sim::with_modes(&[("control.mode", PID_FEEDFORWARD)], &vals, 1e-9);
        let mut worst = 0.0f64;
        s.run(1.5, 1e-3, |s| {
            worst = worst.max((s.get("y_d") - s.get("y")).abs())
        });
        assert!((s.get("y_d") - 0.2).abs() < 1e-4, "demand filter settled");
        errors.push(worst);
    }
    eprintln!("C21: max tracking error at beta 1e9, 1e10, 1e11 Pa: {errors:?} m");
    // Incompressible limit: the error is the oil's compression, ∝ 1/β.
    assert!(errors[0] < 2e-3, "{errors:?}");
    assert!(
        errors[1] < errors[0] / 5.0 && errors[2] < errors[1] / 5.0,
        "{errors:?}"
    );
}

#[test]
fn c22_proportional_feedback_leaves_the_predicted_steady_error() {
    // Ramp demand at v_d with an unmodelled friction of 200 N: e_s = δ / (a0 + b k_p), with
    // a0 = 0 (no spring), δ = F̃_f / m, b = 2 v_d² S / (m |V_f|³) (eq. 2.22, 2.26c).
    let (kp, v_d, f_true, f_model) = (20.0, 0.05, 500.0, 300.0);
    let mut vals = matched(1e10);
    vals.extend_from_slice(&[
        ("control.kp", kp),
        ("control.ki", 0.0),
        ("friction.F_s", f_true),
        ("friction.F_c", f_true),
        ("control.ff_F0", f_model),
        ("y_ref", 0.1),
        ("control.omega_ref", 50.0),
    ]);
    let mut s = Sim::with_modes(&[("control.mode", PID_FEEDFORWARD)], &vals, 1e-10);
    let h = 1e-3;
    s.run(1.5, h, |s| {
        let t = s.t;
        s.set("y_ref", 0.1 + v_d * t);
    });
    let e = s.get("y_d") - s.get("y");
    let v_f = s.get("u_valve") - kp * e;
    let (a_a, a_b, m) = (3.117e-3f64, 2.099e-3f64, 100.0);
    let cv = |w: f64| 0.61 * w * 1e-3 * (2.0 / 870.0f64).sqrt();
    let big_s = a_a.powi(3) / cv(0.012).powi(2) + a_b.powi(3) / cv(0.008).powi(2);
    let b = 2.0 * v_d * v_d * big_s / (m * v_f.abs().powi(3));
    let expected = ((f_true - f_model) / m) / (b * kp);
    assert!(
        (s.get("v") - v_d).abs() < 1e-4 * v_d,
        "steady ramp: v = {}",
        s.get("v")
    );
    assert!(
        (e / expected - 1.0).abs() < 0.05,
        "e_s = {e} m, predicted {expected} m"
    );
    eprintln!("C22: steady error {e:.4e} m, predicted δ/(a0 + b kp) = {expected:.4e} m");
    // With integral action the steady error vanishes (2.26b).
    vals.push(("control.ki", 2000.0));
    let mut s = Sim::with_modes(&[("control.mode", PID_FEEDFORWARD)], &vals, 1e-10);
    s.run(3.0, h, |s| {
        let t = s.t;
        s.set("y_ref", 0.1 + v_d * t);
    });
    assert!(
        (s.get("y_d") - s.get("y")).abs() < 0.02 * expected.abs(),
        "with ki: {}",
        s.get("y_d") - s.get("y")
    );
}

#[test]
fn pi_spool_controller_settles_on_the_demand_with_a_saturated_valve() {
    let mut s = Sim::with_modes(
        &[("control.mode", PI_SPOOL)],
        &[
            ("y_ref", 0.25),
            ("F_ext", 0.0),
            ("control.kp_spool", 0.05),
            ("control.ki_spool", 0.05),
        ],
        1e-7,
    );
    let mut saturated = false;
    s.run(1.0, 1e-3, |s| saturated |= s.get("u_valve") == 1.0);
    assert!(saturated, "a 0.15 m step saturates the valve");
    let e1 = (s.get("y") - 0.25).abs();
    // Stiction stops the piston short (a dead zone); the integrator works it down.
    s.run(6.0, 1e-3, |_| {});
    let e6 = (s.get("y") - 0.25).abs();
    assert!(
        e1 < 1e-3 && e6 < 0.2 * e1,
        "error {e1} m at 1 s, {e6} m at 6 s"
    );
}

/// Ramp-tracking run of the feedforward + PD loop; returns max |e| over the last half.
fn ramp_error(kp: f64, kd: f64) -> f64 {
    let v_d = 0.05;
    let mut vals = matched(1e10);
    vals.extend_from_slice(&[
        ("control.kp", kp),
        ("control.kd", kd),
        ("y_ref", 0.1),
        ("control.omega_ref", 50.0),
        ("cylinder.stroke", 1.0),
    ]);
    let mut s = Sim::with_modes(&[("control.mode", PID_FEEDFORWARD)], &vals, 1e-8);
    let mut worst = 0.0f64;
    s.run(1.0, 1e-3, |s| {
        let t = s.t;
        s.set("y_ref", 0.1 + v_d * t);
        if t > 0.5 {
            worst = worst.max((s.get("y_d") - s.get("y")).abs());
        }
    });
    worst
}

#[test]
fn stability_limits_of_eq_2_26a_are_reproduced() {
    // Error dynamics (2.23) with k_i = 0: ë + (a1 + b k_d) ė + (a0 + b k_p) e = δ, stable iff
    // a1 + b k_d > 0 and a0 + b k_p > 0 (a0 = 0 here: no spring). a1 and b from (2.22b,d).
    let (a_a, a_b, m, v_d) = (3.117e-3f64, 2.099e-3f64, 100.0, 0.05);
    let cv = |w: f64| 0.61 * w * 1e-3 * (2.0 / 870.0f64).sqrt();
    let big_s = a_a.powi(3) / cv(0.012).powi(2) + a_b.powi(3) / cv(0.008).powi(2);
    let v_f = v_d * (big_s / (21e6 * a_a - 1e5 * a_b - (2000.0 * v_d + 300.0))).sqrt();
    let a1 = (2000.0 + 2.0 * v_d / (v_f * v_f) * big_s) / m;
    let b = 2.0 * v_d * v_d * big_s / (m * v_f.powi(3));
    let kd_limit = -a1 / b;
    let stable = ramp_error(20.0, 0.9 * kd_limit);
    let unstable = ramp_error(20.0, 1.1 * kd_limit);
    eprintln!("2.26a: k_d limit {kd_limit:.3} s/m; max|e| {stable:.2e} m at 0.9x, {unstable:.2e} m at 1.1x");
    assert!(stable < 1e-6 && unstable > 1e-3, "{stable} vs {unstable}");
    // a0 + b k_p > 0: a negative proportional gain diverges, a positive one holds.
    let (pos, neg) = (ramp_error(20.0, 0.0), ramp_error(-20.0, 0.0));
    eprintln!("2.26a: max|e| {pos:.2e} m at k_p = 20, {neg:.2e} m at k_p = -20");
    assert!(pos < 1e-5 && neg > 100.0 * pos, "{pos} vs {neg}");
}
