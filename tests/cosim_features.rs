//! What a co-simulation master can use: interpolated inputs, output derivatives and the
//! motion-input causality, checked against exact solutions.

mod common;
use common::{vr, Sim};
use servo_cylinder::fmi2::Status;

const MOTION_INPUT: i32 = 2;

#[test]
fn input_derivatives_make_a_coarse_step_as_good_as_a_fine_one() {
    // F_ext ramps at 4 kN/s: given as value + derivative, 10 ms steps reproduce 1 ms steps.
    let base = [("u", 0.3), ("F_ext", 0.0), ("cylinder.y_start", 0.05)];
    let run = |h: f64, with_rate: bool| {
        let mut s = Sim::new(&base, 1e-9);
        let n = (0.4 / h).round() as usize;
        for k in 0..n {
            let t = k as f64 * h;
            s.set("F_ext", 4000.0 * t);
            if with_rate {
                assert_eq!(
                    s.inst
                        .set_input_derivatives(&[vr("F_ext")], &[1], &[4000.0]),
                    Status::Ok
                );
            }
            assert_eq!(s.inst.do_step(t, h), Status::Ok);
        }
        (s.get("y"), s.get("p_A"))
    };
    let fine = run(1e-3, true);
    let coarse = run(1e-2, true);
    let held = run(1e-2, false);
    let (e_interp, e_held) = ((coarse.0 - fine.0).abs(), (held.0 - fine.0).abs());
    eprintln!("ramp input: |Δy| interpolated {e_interp:.2e} m, held {e_held:.2e} m");
    assert!(e_interp < 1e-7, "{e_interp}");
    assert!(e_held > 100.0 * e_interp, "{e_held} vs {e_interp}");
    // Wrong orders, outputs and NaN are refused.
    let mut s = Sim::new(&base, 1e-6);
    assert_eq!(
        s.inst.set_input_derivatives(&[vr("F_ext")], &[2], &[1.0]),
        Status::Error
    );
    assert_eq!(
        s.inst.set_input_derivatives(&[vr("y")], &[1], &[1.0]),
        Status::Error
    );
    assert_eq!(
        s.inst.set_input_derivatives(&[vr("u")], &[1], &[f64::NAN]),
        Status::Error
    );
}

#[test]
fn output_derivatives_match_the_slope_of_the_outputs() {
    let mut s = Sim::new(&[("u", 0.4), ("F_ext", 500.0)], 1e-11);
    let h = 1e-5;
    s.run(0.3 - h, h, |_| {});
    let names = ["y", "v", "p_A", "p_B", "x_v", "F_rod", "q_A"];
    let before: Vec<f64> = names.iter().map(|n| s.get(n)).collect();
    s.run(0.3, h, |_| {});
    let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    let mut d = vec![0.0; vrs.len()];
    assert_eq!(
        s.inst
            .get_output_derivatives(&vrs, &vec![1; vrs.len()], &mut d),
        Status::Ok
    );
    // Central difference of the outputs over ±h around t = 0.3 s.
    s.run(0.3 + h, h, |_| {});
    let after: Vec<f64> = names.iter().map(|n| s.get(n)).collect();
    for (i, n) in names.iter().enumerate() {
        let slope = (after[i] - before[i]) / (2.0 * h);
        let tol = 1e-3 * slope.abs() + 1e-9;
        assert!(
            (d[i] - slope).abs() < tol.max(1e-3 * d[i].abs()),
            "{n}: derivative {} vs slope {slope}",
            d[i]
        );
    }
    assert_eq!(
        s.inst.get_output_derivatives(&[vr("u")], &[1], &mut d[..1]),
        Status::Error
    );
}

#[test]
fn motion_input_chambers_follow_the_imposed_stroke_exactly() {
    // Closed, leak-free valve; the master pushes the rod out at 5 mm/s: chamber A expands,
    // p_A = p0 − β ln(V_A(t)/V_A(0)) (eq. 2.1b with Q = 0), and F_rod reports the force.
    let (beta, a_a, v_a0, y0, v0, p0) = (1e9, 3.117e-3, 2e-4, 0.1, 0.005, 10e6);
    let mut s = Sim::with_modes(
        &[("load.causality", MOTION_INPUT)],
        &[
            ("u", 0.0),
            ("valve.c_r", 0.0),
            ("cylinder.C_leak", 0.0),
            ("fluid.air_fraction", 1e-12),
            ("fluid.beta", beta),
            ("cylinder.p_A_start", p0),
            ("cylinder.p_B_start", p0),
            ("y_in", y0),
            ("v_in", v0),
            ("friction.F_s", 0.0),
            ("friction.F_c", 0.0),
            ("friction.b", 0.0),
        ],
        1e-10,
    );
    // The master sets the rod position at every communication point.
    s.run(0.1, 1e-2, |s| {
        let t = s.t;
        s.set("y_in", y0 + v0 * t);
    });
    let y = y0 + v0 * 0.1;
    assert!(
        (s.get("y") - y).abs() < 1e-12 && s.get("v") == v0,
        "the rod follows the master"
    );
    let v_a = |y: f64| v_a0 + a_a * y;
    let expected = p0 - beta * (v_a(y) / v_a(y0)).ln();
    assert!(
        (s.get("p_A") / expected - 1.0).abs() < 1e-7,
        "{} vs {expected}",
        s.get("p_A")
    );
    let f_rod = s.get("p_A") * a_a - s.get("p_B") * 2.099e-3;
    assert!((s.get("F_rod") - f_rod).abs() < 1e-6 * f_rod.abs());
}

#[test]
fn outputs_follow_an_input_set_between_steps_without_waiting_for_the_next_step() {
    // Outputs depend directly on inputs (ModelStructure declares no dependencies, so a master
    // may iterate on them): after fmi2SetReal they must already reflect the new value.
    let mut s = Sim::new(&[("u", 0.0), ("F_ext", 100.0), ("valve.c_r", 0.0)], 1e-6);
    s.run(0.01, 1e-3, |_| {});
    assert_eq!(
        s.get("F_f"),
        s.get("p_A") * 3.117e-3 - s.get("p_B") * 2.099e-3 - 100.0
    );
    s.set("u", 0.25);
    assert_eq!(s.get("u_valve"), 0.25);
    s.set("F_ext", 250.0);
    let f_hyd = s.get("p_A") * 3.117e-3 - s.get("p_B") * 2.099e-3;
    assert_eq!(
        s.get("F_f"),
        f_hyd - 250.0,
        "static friction follows the new load at once"
    );
    // Imposed motion: y and v are the new inputs right away; v_in's derivative moves y_in
    // to second order when y_in has no rate of its own.
    let mut m = Sim::with_modes(
        &[("load.causality", MOTION_INPUT)],
        &[("y_in", 0.1), ("v_in", 0.0)],
        1e-9,
    );
    m.run(0.01, 1e-3, |_| {});
    m.set("y_in", 0.12);
    m.set("v_in", 0.02);
    assert_eq!((m.get("y"), m.get("v")), (0.12, 0.02));
    assert_eq!(
        m.inst.set_input_derivatives(&[vr("v_in")], &[1], &[0.5]),
        Status::Ok
    );
    assert_eq!(m.inst.do_step(0.01, 0.01), Status::Ok);
    let expected = 0.12 + 0.02 * 0.01 + 0.5 * 0.5 * 0.01 * 0.01;
    assert!((m.get("y") - expected).abs() < 1e-15 && (m.get("v") - 0.025).abs() < 1e-15);
}

#[test]
fn an_imposed_rest_is_held_by_static_friction_and_a_stop_takes_the_velocity() {
    let mut m = Sim::with_modes(
        &[("load.causality", MOTION_INPUT)],
        &[
            ("y_in", 0.1),
            ("v_in", 0.0),
            ("u", 0.0),
            ("cylinder.p_A_start", 1e6),
            ("cylinder.p_B_start", 1e6),
        ],
        1e-9,
    );
    let f_hyd = 1e6 * (3.117e-3 - 2.099e-3); // 1018 N, beyond F_s = 400 N
    assert!((m.get("F_f") - 400.0).abs() < 1e-9 && (m.get("F_rod") - (f_hyd - 400.0)).abs() < 1e-6);
    // Pushed past the stroke end: pinned there, and the chambers see no velocity.
    m.set("y_in", 0.35);
    m.set("v_in", 0.1);
    assert_eq!((m.get("y"), m.get("v")), (0.3, 0.0));
}

#[test]
fn a_system_at_rest_skips_its_steps_and_wakes_on_an_input() {
    // The default experiment ends held at the extended stop: after a while a communication
    // step moves no state by more than 1e-9 of its tolerance, and the identical steps after
    // it are skipped, but one in 1,000 which re-checks the rest.
    let mut s = Sim::new(&[], 1e-6);
    s.run(5.0, 1e-3, |_| {});
    let m = s.inst.model().expect("initialized");
    let (x_rest, steps) = (m.x, m.stats().steps);
    let scale = servo_cylinder::solver::HybridSystem::scale(&m.sys);
    let atol = |i: usize, x: &[f64]| 1e-6 * (scale[i] + x[i].abs());
    // Skipping is sound only where the state would not move: every derivative is far below
    // what one second could make visible at the tolerance (atol = rtol · scale).
    let dx = m.derivatives();
    for i in 0..dx.len() {
        assert!(
            dx[i].abs() * 1.0 < 1e-6 * 1e-6 * scale[i],
            "state {i}: dx = {:e}",
            dx[i]
        );
    }
    let y = s.get("y");
    s.run(6.0, 1e-3, |_| {});
    let m = s.inst.model().expect("initialized");
    for i in 0..x_rest.len() {
        assert!(
            (m.x[i] - x_rest[i]).abs() <= 1e-6 * atol(i, &x_rest),
            "state {i}"
        );
    }
    let taken = m.stats().steps - steps;
    assert!(
        taken <= 3,
        "1,000 steps at rest took {taken} internal steps"
    );
    assert_eq!(s.get("y"), y);
    assert_eq!(s.inst.last_successful_time(), 6.0);
    // An FMU state taken at rest restores to the same skipping run, bit for bit.
    let blob = s.inst.save_state();
    s.run(6.5, 1e-3, |_| {});
    let after: Vec<f64> = ["y", "p_A", "p_B", "x_v"]
        .iter()
        .map(|n| s.get(n))
        .collect();
    assert_eq!(s.inst.restore_state(&blob), Ok(()));
    s.t = 6.0;
    s.run(6.5, 1e-3, |_| {});
    let again: Vec<f64> = ["y", "p_A", "p_B", "x_v"]
        .iter()
        .map(|n| s.get(n))
        .collect();
    assert_eq!(after, again);
    // A new command wakes it: the spool moves, steps are taken again.
    let resting = s.stats().steps;
    s.set("u", -0.5);
    s.run(6.6, 1e-3, |_| {});
    assert!(s.stats().steps > resting + 100, "{:?}", s.stats());
    assert!(
        s.get("x_v") < 0.0 && s.get("y") < y - 1e-3,
        "the piston retracts"
    );
    // A different step length is not a repetition either.
    let mut t = Sim::new(&[], 1e-6);
    t.run(5.0, 1e-3, |_| {});
    let before = t.stats().steps;
    assert_eq!(t.inst.do_step(5.0, 2e-3), Status::Ok);
    assert!(t.stats().steps > before);
}

#[test]
fn an_fmu_state_taken_in_motion_restores_bit_for_bit() {
    // A 5 Hz command keeps the spool and piston moving; a 20 g load makes the integrator
    // switch between its explicit and implicit methods: several internal steps per
    // communication step, the step size, the method and the Newton matrix's h_W changing on
    // the way. A restored run takes the very same steps, in this instance (whose scratch
    // factors belong to a later h_W by then) and in a fresh one.
    let drive = |s: &mut Sim, t_end: f64| -> Vec<u64> {
        let mut trace = Vec::new();
        s.run(t_end, 1e-3, |s| {
            s.set("u", 0.8 * (2.0 * std::f64::consts::PI * 5.0 * s.t).sin());
            trace.extend(["y", "p_A", "p_B", "x_v"].map(|n| s.get(n).to_bits()));
        });
        trace
    };
    let light = [("load.m", 0.02)];
    let mut s = Sim::new(&light, 1e-6);
    drive(&mut s, 0.3);
    let blob = s.inst.save_state();
    let before = s.stats();
    let expected = drive(&mut s, 0.45);
    let after = s.stats();
    assert!(
        after.steps - before.steps > 300,
        "several internal steps per communication step: {after:?}"
    );
    assert!(
        after.explicit_steps > before.explicit_steps
            && after.steps - before.steps > after.explicit_steps - before.explicit_steps
            && after.jacobians > before.jacobians,
        "both methods: {before:?} {after:?}"
    );
    assert_eq!(s.inst.restore_state(&blob), Ok(()));
    s.t = 0.3;
    assert!(drive(&mut s, 0.45) == expected, "rolled back in place");
    let mut fresh = Sim::new(&light, 1e-6);
    assert_eq!(fresh.inst.restore_state(&blob), Ok(()));
    fresh.t = 0.3;
    assert!(
        drive(&mut fresh, 0.45) == expected,
        "restored in a fresh instance"
    );
}
