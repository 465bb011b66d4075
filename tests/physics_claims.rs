//! Seed claims checked on the whole model through the integrator (claim numbers as
//! docs/model.md's References explain). Component-level claims (C4, C5, C6, C1 on the
//! chamber law) are unit tests beside their components.

mod common;
use common::Sim;

/// Turbulent, leak-free valve and friction-free piston on a long stroke, so steady motion
/// lasts; viscous damping b settles the hydraulic resonance quickly.
fn steady_base() -> Vec<(&'static str, f64)> {
    vec![
        ("cylinder.stroke", 3.0),
        ("cylinder.y_start", 1.5),
        ("cylinder.V_A0", 1e-4),
        ("cylinder.V_B0", 1e-4),
        ("cylinder.C_leak", 0.0),
        ("valve.c_r", 0.0),
        ("friction.F_s", 0.0),
        ("friction.F_c", 0.0),
        ("friction.b", 0.0),
        ("fluid.air_fraction", 1e-9),
        ("load.m", 20.0),
        ("cylinder.p_A_start", 10e6),
        ("cylinder.p_B_start", 10e6),
    ]
}

/// Runs to steady velocity and returns (p_A, p_B, q_A, q_B, v, F_f).
fn steady(extra: &[(&'static str, f64)]) -> (f64, f64, f64, f64, f64, f64) {
    let mut vals = steady_base();
    vals.extend_from_slice(extra);
    let mut s = Sim::new(&vals, 1e-9);
    s.run(3.0, 1e-3, |_| {});
    let v1 = s.get("v");
    s.run(3.1, 1e-3, |_| {});
    let v2 = s.get("v");
    assert!(
        (v2 - v1).abs() < 1e-6 * v2.abs().max(1e-3),
        "not steady: v {v1} -> {v2}"
    );
    (
        s.get("p_A"),
        s.get("p_B"),
        s.get("q_A"),
        s.get("q_B"),
        v2,
        s.get("F_f"),
    )
}

#[test]
fn c2_c3_steady_flows_follow_the_areas_and_forces_balance() {
    let (a_a, a_b, f_ext, p_s) = (3.117e-3, 2.099e-3, 3000.0, 21e6);
    for u in [0.4, -0.4] {
        let (pa, pb, qa, qb, v, ff) = steady(&[("u", u), ("F_ext", f_ext), ("friction.b", 5000.0)]);
        assert!(v * u > 0.0);
        // C2: Q1 = A_A v, Q2 (leaving B) = A_B v.
        assert!(
            (qa / (a_a * v) - 1.0).abs() < 1e-4,
            "q_A {qa} vs {}",
            a_a * v
        );
        assert!(
            (-qb / (a_b * v) - 1.0).abs() < 1e-4,
            "q_B {qb} vs {}",
            a_b * v
        );
        // C3: P1 A_A − P2 A_B = F_L + F_f(v), with F_f = b v here.
        assert!((ff - 5000.0 * v).abs() < 1e-9 * 5000.0);
        let imbalance = pa * a_a - pb * a_b - f_ext - ff;
        assert!(
            imbalance.abs() < 1e-4 * p_s * a_a,
            "force imbalance {imbalance} N"
        );
    }
}

#[test]
fn c10_area_matched_single_rod_pressures() {
    let (a_a, a_b, f_l, p_p, p_t) = (3.117e-3, 2.099e-3, 5000.0, 21e6, 1e5);
    let w_b = 0.012 * a_b / a_a;
    for u in [0.5, -0.5] {
        let (p1, p2, _, _, v, ff) = steady(&[
            ("u", u),
            ("F_ext", f_l),
            ("valve.w_A", 0.012),
            ("valve.w_B", w_b),
            ("friction.b", 4000.0),
        ]);
        let sum = a_a + a_b;
        if u > 0.0 {
            // Extension (2.5b–d).
            let e1 = ((p_p + p_t) * a_b + f_l + ff) / sum;
            let e2 = ((p_p + p_t) * a_a - f_l - ff) / sum;
            assert!((p1 - e1).abs() < 1e-3 * p_p, "P1 {p1} vs {e1}");
            assert!((p2 - e2).abs() < 1e-3 * p_p, "P2 {p2} vs {e2}");
            let drop = (p_p * a_a - p_t * a_b - f_l - ff) / sum;
            assert!(
                ((p_p - p1) - drop).abs() < 1e-3 * p_p && ((p2 - p_t) - drop).abs() < 1e-3 * p_p
            );
        } else {
            // Retraction: P1 − PT = PP − P2 = (PP A_B − PT A_A + F_L + F_f)/(A_A + A_B).
            assert!(v < 0.0 && ff < 0.0);
            let drop = (p_p * a_b - p_t * a_a + f_l + ff) / sum;
            assert!(
                ((p1 - p_t) - drop).abs() < 1e-3 * p_p,
                "P1 − PT {} vs {drop}",
                p1 - p_t
            );
            assert!(
                ((p_p - p2) - drop).abs() < 1e-3 * p_p,
                "PP − P2 {} vs {drop}",
                p_p - p2
            );
        }
    }
}

/// Symmetric servomotor: equal areas, equal port widths.
fn symmetric(extra: &[(&'static str, f64)]) -> (f64, f64, f64, f64, f64, f64) {
    let mut vals = vec![("cylinder.A_B", 3.117e-3), ("valve.w_B", 0.012)];
    vals.extend_from_slice(extra);
    steady(&vals)
}

#[test]
fn c8_c49_symmetric_unloaded_pressures_sit_at_half_supply() {
    let (p_p, p_t, a) = (21e6, 1e5, 3.117e-3);
    for u in [0.2, 0.6, -0.2, -0.6] {
        // A little viscous friction damps the resonance; its force b v/A is accounted for.
        let b = 2000.0;
        let (pa, pb, qa, _, v, _) = symmetric(&[("u", u), ("F_ext", 0.0), ("friction.b", b)]);
        let mid = 0.5 * (p_p + p_t);
        let half = 0.5 * b * v / a;
        assert!((pa - (mid + half)).abs() < 1e-3 * p_p, "u {u}: p_A {pa}");
        assert!((pb - (mid - half)).abs() < 1e-3 * p_p, "u {u}: p_B {pb}");
        // C8: Q = C_d x w sqrt((P_P − P_T)/ρ) (no load, equal drops).
        let x = u * 1e-3;
        // The viscous force b v takes b|v|/A from the drop across the two metering edges.
        let q = 0.61 * x * 0.012 * ((p_p - p_t - b * v.abs() / a) / 870.0f64).sqrt();
        assert!((qa / q - 1.0).abs() < 1e-4, "u {u}: Q {qa} vs {q}");
    }
}

#[test]
fn c49_open_centre_servomotor_at_rest_holds_half_supply() {
    // Underlapped (open-centre) valve at null, no load: p1 = p2 = (ps + pT)/2 at rest.
    let laps = [
        ("valve.overlap_PA", -1e-4),
        ("valve.overlap_AT", -1e-4),
        ("valve.overlap_PB", -1e-4),
        ("valve.overlap_BT", -1e-4),
    ];
    let mut extra = vec![("u", 0.0), ("F_ext", 0.0), ("friction.b", 2000.0)];
    extra.extend_from_slice(&laps);
    let (pa, pb, _, _, v, _) = symmetric(&extra);
    let mid = 0.5 * (21e6 + 1e5);
    assert!(v.abs() < 1e-9, "v {v}");
    assert!(
        (pa - mid).abs() < 1e-3 * 21e6 && (pb - mid).abs() < 1e-3 * 21e6,
        "{pa} {pb}"
    );
}

#[test]
fn c9_symmetric_loaded_pressure_sum_is_supply_plus_tank() {
    let (p_p, p_t, a, b) = (21e6, 1e5, 3.117e-3, 2000.0);
    for f_l in [5000.0, -8000.0] {
        let (pa, pb, _, _, v, ff) = symmetric(&[("u", 0.5), ("F_ext", f_l), ("friction.b", b)]);
        assert!((ff - b * v).abs() < 1e-6);
        assert!(
            ((pa - pb) - (f_l + ff) / a).abs() < 1e-3 * p_p,
            "ΔP {} vs {}",
            pa - pb,
            (f_l + ff) / a
        );
        assert!(
            ((pa + pb) - (p_p + p_t)).abs() < 1e-3 * p_p,
            "ΣP {}",
            pa + pb
        );
    }
}

#[test]
fn c1_blocked_piston_pressure_slope_through_the_integrator() {
    // Piston held by huge stiction; leak-free valve slightly open: dP1/dt = β Q1 / V1.
    let (beta, v_a0, a_a, y0) = (1.2e9, 2e-4, 3.117e-3, 0.1);
    let mut s = Sim::new(
        &[
            ("u", 0.05),
            ("F_ext", 0.0),
            ("friction.F_s", 1e9),
            ("friction.F_c", 0.0),
            ("valve.c_r", 0.0),
            ("cylinder.C_leak", 0.0),
            ("fluid.beta", beta),
            ("fluid.air_fraction", 1e-12),
            ("cylinder.p_A_start", 5e6),
            ("cylinder.y_start", y0),
        ],
        1e-10,
    );
    s.run(0.02, 1e-3, |_| {});
    let (p0, q0) = (s.get("p_A"), s.get("q_A"));
    let h = 1e-5;
    s.run(0.02 + h, h, |_| {});
    let (p1, q1) = (s.get("p_A"), s.get("q_A"));
    assert_eq!(s.get("v"), 0.0);
    let slope = (p1 - p0) / h;
    let expected = beta * 0.5 * (q0 + q1) / (v_a0 + a_a * y0);
    assert!(
        (slope / expected - 1.0).abs() < 1e-6,
        "{slope} vs {expected}"
    );
}

#[test]
fn closed_cylinder_oscillates_at_the_hydraulic_natural_frequency() {
    // C1 (derived): k_h = β (A_A²/V_A + A_B²/V_B), ω_h = sqrt(k_h / m). Valve closed and
    // leak-free, no friction; a load step starts a small free oscillation.
    let (beta, a_a, a_b, v_a0, v_b0, m, y0, stroke) =
        (1e9, 3.117e-3, 2.099e-3, 2e-4, 2e-4, 500.0, 0.15, 0.3);
    let p0 = 10e6;
    let f_balance = p0 * (a_a - a_b);
    let mut s = Sim::new(
        &[
            ("u", 0.0),
            ("valve.c_r", 0.0),
            ("cylinder.C_leak", 0.0),
            ("friction.F_s", 0.0),
            ("friction.F_c", 0.0),
            ("friction.b", 0.0),
            ("fluid.air_fraction", 1e-12),
            ("load.m", m),
            ("cylinder.p_A_start", p0),
            ("cylinder.p_B_start", p0),
            ("cylinder.y_start", y0),
            ("F_ext", f_balance + 200.0),
        ],
        1e-10,
    );
    let mut crossings = Vec::new();
    let mut last = 0.0;
    s.run(0.2, 1e-5, |s| {
        let v = s.get("v");
        if last > 0.0 && v <= 0.0 {
            crossings.push(s.t);
        }
        last = v;
    });
    let v_a = v_a0 + a_a * y0;
    let v_b = v_b0 + a_b * (stroke - y0);
    let k_h = beta * (a_a * a_a / v_a + a_b * a_b / v_b);
    let period = 2.0 * std::f64::consts::PI / (k_h / m).sqrt();
    assert!(crossings.len() >= 5, "{crossings:?}");
    let measured = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    assert!(
        (measured / period - 1.0).abs() < 0.01,
        "period {measured} vs {period}"
    );
}

#[test]
fn a_stuck_piston_does_not_creep_and_an_exact_balance_does_not_chatter() {
    // Load within stiction on a leak-free closed valve: exactly stuck, forever.
    let (a_a, a_b, f_s) = (3.117e-3, 2.099e-3, 400.0);
    let p0 = 1e6;
    for f_app in [0.0, 399.0, -399.0, f_s, -f_s] {
        let mut s = Sim::new(
            &[
                ("u", 0.0),
                ("valve.c_r", 0.0),
                ("cylinder.C_leak", 0.0),
                ("cylinder.p_A_start", p0),
                ("cylinder.p_B_start", p0),
                ("F_ext", p0 * (a_a - a_b) - f_app),
            ],
            1e-6,
        );
        let y0 = s.get("y");
        let at_threshold = f_app.abs() == f_s;
        s.run(10.0, 0.1, |s| {
            if !at_threshold {
                assert_eq!(s.get("v"), 0.0);
                assert_eq!(s.get("y"), y0);
            }
        });
        let stats = s.stats();
        if at_threshold {
            // Exactly at breakaway the rounding of F_app decides; at most one switch, then
            // the Stribeck slope carries the piston away: no switching back and forth.
            assert!(stats.events <= 1, "F_app = {f_app}: {stats:?}");
        } else {
            assert!(
                (s.get("F_f") - f_app).abs() < 1e-6,
                "static friction holds the load"
            );
            assert_eq!(stats.events, 0, "F_app = {f_app}: {stats:?}");
        }
        assert!(
            stats.steps < 3000,
            "F_app = {f_app}: bounded work at rest, {stats:?}"
        );
    }
    // Frictionless piston in exact equilibrium (equal areas and pressures, no load): no
    // motion, no event, and the step size grows to its cap instead of shrinking.
    let mut s = Sim::new(
        &[
            ("u", 0.0),
            ("valve.c_r", 0.0),
            ("cylinder.A_B", a_a),
            ("friction.F_s", 0.0),
            ("friction.F_c", 0.0),
            ("F_ext", 0.0),
        ],
        1e-6,
    );
    s.run(10.0, 1.0, |s| assert_eq!(s.get("v"), 0.0));
    let stats = s.stats();
    assert!(
        stats.events == 0 && stats.steps < 1100 && stats.rejected == 0,
        "{stats:?}"
    );
}
