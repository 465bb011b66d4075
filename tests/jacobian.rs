//! The integrator's Jacobian by automatic differentiation (`Dynamics::state_jacobian`, dual
//! numbers of 12 lanes, two evaluations for the members with more moving states) against an
//! independent Richardson-extrapolated central difference of the f64 right-hand side, for
//! every valve member, control mode and supply, at states a co-simulation run reached.
//! `cargo test --release --test jacobian -- --nocapture` prints the measured errors.

mod common;

use common::Sim;
use servo_cylinder::model::N_STATES;
use servo_cylinder::solver::HybridSystem;

/// Largest error of the AD Jacobian, each entry relative to the largest scaled entry of its
/// row: |ΔJ_ij| s_j / max_k |J_ik| s_k with s the integrator's state scales. Also checks that
/// the rows and columns of the states held constant are 0 and that the HybridSystem hook
/// hands the same matrix to the integrator.
fn jacobian_error(sim: &Sim) -> f64 {
    let m = sim.inst.model().expect("initialized");
    let (sys, t, x) = (&m.sys, m.t, m.x);
    let scale = sys.scale();
    let active = sys.active();
    let mut ad = [[0.0; N_STATES]; N_STATES];
    sys.state_jacobian(t, &x, &mut ad);
    let mut hook = [[0.0; N_STATES]; N_STATES];
    assert!(
        sys.jacobian(t, &x, &mut hook),
        "the model forms its own Jacobian"
    );
    assert_eq!(ad, hook);
    let f = |xp: &[f64; N_STATES]| {
        let mut d = [0.0; N_STATES];
        sys.rhs(t, xp, &mut d);
        d
    };
    let f0 = f(&x);
    // Difference quotients of step σh (σ = ±1: one-sided, 0: central), Richardson-extrapolated.
    let quotient = |j: usize, h: f64, side: f64| {
        let at = |k: f64| {
            let (mut up, mut down) = (x, x);
            up[j] += k * h * if side == 0.0 { 1.0 } else { side };
            down[j] -= k * h;
            let a = f(&up);
            let b = if side == 0.0 { f(&down) } else { f0 };
            let span = if side == 0.0 {
                2.0 * k * h
            } else {
                side * k * h
            };
            std::array::from_fn::<f64, N_STATES, _>(|i| (a[i] - b[i]) / span)
        };
        let (wide, narrow) = (at(2.0), at(1.0));
        // Central: O(h²) → O(h⁴); one-sided: O(h) → O(h²).
        let w = if side == 0.0 { 4.0 } else { 2.0 };
        std::array::from_fn::<f64, N_STATES, _>(|i| (w * narrow[i] - wide[i]) / (w - 1.0))
    };
    // A state resting exactly on a kink (a closed relief valve at s = 0, a spool at a lap)
    // has one-sided derivatives; the dual number follows the branch of the state's own side,
    // so each column is compared with the closest of the central and one-sided quotients.
    let mut fd = [[[0.0; N_STATES]; N_STATES]; 3];
    for j in (0..N_STATES).filter(|&j| active[j]) {
        let h = 2e-6 * scale[j].max(x[j].abs() * 1e-3);
        for (k, side) in [0.0, 1.0, -1.0].into_iter().enumerate() {
            let col = quotient(j, h, side);
            for i in 0..N_STATES {
                fd[k][i][j] = col[i];
            }
        }
    }
    let mut worst: f64 = 0.0;
    for i in (0..N_STATES).filter(|&i| active[i]) {
        let row = (0..N_STATES)
            .map(|j| fd[0][i][j].abs() * scale[j])
            .fold(0.0, f64::max);
        for j in 0..N_STATES {
            if !active[j] {
                assert_eq!(ad[i][j], 0.0, "column {j} of a constant state");
                continue;
            }
            if row > 0.0 {
                let e = (0..3)
                    .map(|k| (ad[i][j] - fd[k][i][j]).abs() * scale[j] / row)
                    .fold(f64::INFINITY, f64::min);
                if e > 1e-6 {
                    println!(
                        "  df{i}/dx{j}: AD {:e}, differences (central, +, -) {:e} {:e} {:e}",
                        ad[i][j], fd[0][i][j], fd[1][i][j], fd[2][i][j]
                    );
                }
                worst = worst.max(e);
            } else {
                assert_eq!(ad[i][j], 0.0, "row {i} is 0 in the differences");
            }
        }
    }
    worst
}

#[test]
fn the_automatic_jacobian_matches_finite_differences_in_every_configuration() {
    type Case<'a> = (&'a str, &'a [(&'a str, i32)], &'a [(&'a str, f64)], f64);
    let cases: [Case; 10] = [
        ("ideal servovalve, extending", &[], &[], 0.5),
        ("ideal servovalve, slipping back", &[], &[], 0.004),
        (
            "pi_spool loop, fixed pump",
            &[("control.mode", 3), ("supply.model", 2)],
            &[("control.ki_spool", 0.05), ("y_ref", 0.15)],
            0.3,
        ),
        (
            "pid_feedforward, compensated pump",
            &[("control.mode", 2), ("supply.model", 3)],
            &[("y_ref", 0.3)],
            0.2,
        ),
        ("proportional valve", &[("valve.model", 2)], &[], 0.2),
        ("solenoid valve", &[("valve.model", 3)], &[("u", 0.3)], 0.05),
        ("EHSV", &[("valve.model", 4)], &[], 0.05),
        (
            "pilot-operated, switching PWM",
            &[("valve.model", 5)],
            &[],
            0.05,
        ),
        (
            "pilot-operated, averaged drive",
            &[("valve.model", 5), ("valve.pilot.drive", 2)],
            &[],
            0.03,
        ),
        (
            "motion input",
            &[("load.causality", 2)],
            &[("y_in", 0.3), ("v_in", 0.05)],
            0.1,
        ),
    ];
    for (what, enums, values, t) in cases {
        let mut sim = Sim::with_modes(enums, values, 1e-8);
        sim.run(t, 1e-3, |_| {});
        let e = jacobian_error(&sim);
        println!("{what} at t = {t} s: largest relative error of the AD Jacobian {e:.2e}");
        assert!(e < 1e-7, "{what}: {e:e}");
    }
}
