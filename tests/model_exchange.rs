//! Model exchange through the generic instance (the code behind the C ABI): directional
//! derivatives against an independent difference quotient, the declared nominals against the
//! model's own scales, and the state carried from co-simulation into model exchange.
//! `cargo test --release --test model_exchange -- --nocapture` prints the measured errors.

mod common;

use common::{vr, Sim};
use servo_cylinder::fmi2::instance::{Instance, Phase};
use servo_cylinder::fmi2::{Causality, Interface, Model, Status};
use servo_cylinder::ExportedModel as M;

/// A model-exchange instance in continuous-time mode at the state a co-simulation run of the
/// given configuration reached at `t` (its FMU state carried over).
fn me_at(enums: &[(&str, i32)], values: &[(&str, f64)], t: f64) -> Instance<M> {
    let mut cs = Sim::with_modes(enums, values, 1e-8);
    cs.run(t, 1e-3, |_| {});
    let blob = cs.inst.save_state();
    let mut me = common::instantiate(Interface::ModelExchange);
    me.restore_state(&blob).unwrap();
    assert_eq!(me.phase, Phase::EventMode);
    assert_eq!(me.enter_continuous_time_mode(), Status::Ok);
    me
}

/// The unknowns: every state derivative, then every output.
fn unknowns() -> Vec<u32> {
    M::STATES
        .iter()
        .map(|s| s.der_vr)
        .chain(
            M::variables()
                .iter()
                .filter(|v| v.causality == Causality::Output)
                .map(|v| v.vr),
        )
        .collect()
}

/// The unknowns' values at the instance's point.
fn evaluate(me: &mut Instance<M>) -> Vec<f64> {
    let n = M::STATES.len();
    let mut dx = vec![0.0; n];
    assert_eq!(me.get_derivatives(&mut dx), Status::Ok);
    let outs: Vec<u32> = unknowns()[n..].to_vec();
    let mut o = vec![0.0; outs.len()];
    assert_eq!(me.get_real(&outs, &mut o), Status::Ok);
    dx.extend(o);
    dx
}

/// How the independent reference columns are formed.
#[derive(Clone, Copy)]
enum Reference {
    /// Difference quotients of relative steps 2h and h, Richardson-extrapolated (central:
    /// truncation O(h⁴) where the model is smooth; one-sided: O(h²)).
    Richardson(f64),
    /// Plain difference quotients of relative step h (O(h) where the model is only C¹).
    Plain(f64),
}

/// Columns of the Jacobian for known `vr` by independent difference quotients through
/// fmi2SetContinuousStates / fmi2SetReal: [central, forward, backward]. A state resting
/// exactly on a kink (a coil that carries no current, a closed relief valve) has one-sided
/// derivatives, and the FMU's follow the side the model's branches take.
fn independent_columns(
    me: &mut Instance<M>,
    known: u32,
    scale: f64,
    r: Reference,
) -> [Vec<f64>; 3] {
    match r {
        Reference::Plain(h) => quotients(me, known, h * scale),
        Reference::Richardson(h) => {
            let wide = quotients(me, known, 2.0 * h * scale);
            let narrow = quotients(me, known, h * scale);
            std::array::from_fn(|k| {
                let w = if k == 0 { 4.0 } else { 2.0 };
                narrow[k]
                    .iter()
                    .zip(&wide[k])
                    .map(|(n, o)| (w * n - o) / (w - 1.0))
                    .collect()
            })
        }
    }
}

/// [central, forward, backward] difference quotients of step h.
fn quotients(me: &mut Instance<M>, known: u32, h: f64) -> [Vec<f64>; 3] {
    let n = M::STATES.len();
    let mut x0 = vec![0.0; n];
    assert_eq!(me.get_continuous_states(&mut x0), Status::Ok);
    let state = M::STATES.iter().position(|s| s.vr == known);
    let at = |me: &mut Instance<M>, d: f64| {
        match state {
            Some(i) => {
                let mut x = x0.clone();
                x[i] += d;
                assert_eq!(me.set_continuous_states(&x), Status::Ok);
            }
            None => {
                let mut u = [0.0];
                assert_eq!(me.get_real(&[known], &mut u), Status::Ok);
                assert_eq!(me.set_real(&[known], &[u[0] + d]), Status::Ok);
            }
        }
        let v = evaluate(me);
        match state {
            Some(_) => assert_eq!(me.set_continuous_states(&x0), Status::Ok),
            None => {
                let mut u = [0.0];
                assert_eq!(me.get_real(&[known], &mut u), Status::Ok);
                assert_eq!(me.set_real(&[known], &[u[0] - d]), Status::Ok);
            }
        }
        v
    };
    let (plus, minus, here) = (at(me, h), at(me, -h), evaluate(me));
    let q = |a: &[f64], b: &[f64], span: f64| -> Vec<f64> {
        a.iter().zip(b).map(|(a, b)| (a - b) / span).collect()
    };
    [
        q(&plus, &minus, 2.0 * h),
        q(&plus, &here, h),
        q(&here, &minus, h),
    ]
}

/// Largest error of the FMU's directional derivatives over all knowns (active states and
/// the inputs u, F_ext, p_S) and unknowns, each entry relative to the largest scaled
/// sensitivity of its unknown: |ΔJ_ij| s_j / max_k |J_ik| s_k, s = the knowns' scales.
fn directional_error(me: &mut Instance<M>, reference: Reference) -> f64 {
    let n = M::STATES.len();
    let mut nominal = vec![0.0; n];
    assert_eq!(me.get_nominals(&mut nominal), Status::Ok);
    let mut x = vec![0.0; n];
    assert_eq!(me.get_continuous_states(&mut x), Status::Ok);
    let mut knowns: Vec<(u32, f64)> = Vec::new();
    let mut dx = vec![0.0; n];
    assert_eq!(me.get_derivatives(&mut dx), Status::Ok);
    for (i, s) in M::STATES.iter().enumerate() {
        knowns.push((s.vr, nominal[i].max(x[i].abs())));
    }
    for name in ["u", "F_ext", "p_S"] {
        let mut v = [0.0];
        assert_eq!(me.get_real(&[vr(name)], &mut v), Status::Ok);
        knowns.push((vr(name), if v[0] != 0.0 { v[0].abs() } else { 1.0 }));
    }
    let unknowns = unknowns();
    let mut fmu_cols = Vec::new();
    let mut fd_cols = Vec::new();
    for &(k, scale) in &knowns {
        let mut col = vec![0.0; unknowns.len()];
        assert_eq!(
            me.get_directional_derivative(&unknowns, &[k], &[1.0], &mut col),
            Status::Ok
        );
        fmu_cols.push(col);
        fd_cols.push(independent_columns(me, k, scale, reference));
    }
    let mut worst: f64 = 0.0;
    for i in 0..unknowns.len() {
        let row_max = (0..knowns.len())
            .map(|j| fd_cols[j][0][i].abs() * knowns[j].1)
            .fold(0.0, f64::max);
        if row_max == 0.0 {
            for col in &fmu_cols {
                assert_eq!(col[i], 0.0, "unknown {} moves in the FMU only", unknowns[i]);
            }
            continue;
        }
        for j in 0..knowns.len() {
            let e = fd_cols[j]
                .iter()
                .map(|fd| (fmu_cols[j][i] - fd[i]).abs() * knowns[j].1 / row_max)
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(e);
        }
    }
    // Linearity in the seed: one call with a combined seed equals the sum of the columns.
    let (a, b) = (0.7, -1.3);
    let (ka, kb) = (knowns[2], knowns[5]);
    let mut combined = vec![0.0; unknowns.len()];
    assert_eq!(
        me.get_directional_derivative(
            &unknowns,
            &[ka.0, kb.0],
            &[a / ka.1, b / kb.1],
            &mut combined
        ),
        Status::Ok
    );
    for i in 0..unknowns.len() {
        let sum = a / ka.1 * fmu_cols[2][i] + b / kb.1 * fmu_cols[5][i];
        let row = fmu_cols.iter().map(|c| c[i].abs()).fold(0.0, f64::max);
        assert!(
            (combined[i] - sum).abs() <= 1e-5 * row.max(1e-300),
            "unknown {i}"
        );
    }
    worst
}

#[test]
fn directional_derivatives_match_an_independent_central_difference() {
    // (what, enumerations, values, time [s], tolerance). The FMU's derivatives are exact (dual
    // numbers); the errors measured are those of the Richardson-extrapolated reference.
    type Case<'a> = (
        &'a str,
        &'a [(&'a str, i32)],
        &'a [(&'a str, f64)],
        f64,
        f64,
    );
    let cases: [Case; 7] = [
        ("default run, extending", &[], &[], 0.5, 1e-8),
        ("default run, slipping back", &[], &[], 0.004, 1e-8),
        (
            "pi_spool position loop with a fixed pump",
            &[("control.mode", 3), ("supply.model", 2)],
            &[("control.ki_spool", 0.05), ("y_ref", 0.15)],
            0.3,
            1e-8,
        ),
        (
            "solenoid valve",
            &[("valve.model", 3)],
            &[("u", 0.3)],
            0.05,
            1e-8,
        ),
        ("EHSV", &[("valve.model", 4)], &[], 0.05, 1e-8),
        (
            "pilot-operated valve",
            &[("valve.model", 5)],
            &[],
            0.05,
            1e-8,
        ),
        (
            "pid_feedforward with a compensated pump",
            &[("control.mode", 2), ("supply.model", 3)],
            &[("y_ref", 0.3)],
            0.2,
            1e-8,
        ),
    ];
    for (what, enums, values, t, tol) in cases {
        let mut me = me_at(enums, values, t);
        let e = directional_error(&mut me, Reference::Richardson(1e-5));
        println!(
            "{what} at t = {t} s: largest relative error of the directional derivatives {e:.2e}"
        );
        assert!(e < tol, "{what}: {e:e}");
    }
}

#[test]
fn at_a_once_differentiable_point_the_differences_converge_to_the_directional_derivatives() {
    // Held at the extended stop, chamber A sits at the supply pressure: the P→A drop is ~0,
    // where the laminar–turbulent orifice law is only C¹ (a Δp·|Δp| term) and strongly curved,
    // so difference quotients of practical steps are far off (4 % at 1e-4). Their error must
    // fall with the step towards the FMU's exact derivatives (measured: 100× per decade).
    let mut me = me_at(&[], &[], 1.5);
    let errors: Vec<f64> = [1e-4, 1e-5, 1e-6]
        .iter()
        .map(|&h| directional_error(&mut me, Reference::Plain(h)))
        .collect();
    println!(
        "at the extended stop: errors of central differences of steps 1e-4, 1e-5, 1e-6: {errors:?}"
    );
    assert!(
        errors[1] < 0.3 * errors[0] && errors[2] < 0.3 * errors[1],
        "{errors:?}"
    );
    assert!(errors[2] < 1e-4, "{errors:?}");
}

#[test]
fn declared_nominals_are_the_model_scales_at_the_default_parameters() {
    let mut me = me_at(&[], &[], 0.0);
    let mut n = vec![0.0; M::STATES.len()];
    assert_eq!(me.get_nominals(&mut n), Status::Ok);
    for (s, &model) in M::STATES.iter().zip(&n) {
        let ratio = s.nominal / model;
        println!(
            "{}: declared nominal {} vs model scale {model:.4e}",
            s.name, s.nominal
        );
        assert!(
            (ratio - 1.0).abs() < 0.02,
            "{}: {} vs {model}",
            s.name,
            s.nominal
        );
    }
}

#[test]
fn an_end_stop_reached_in_continuous_time_waits_for_the_event_and_then_projects() {
    // Just before the impact (co-simulation: 1.0236454 s), step the states past the stop by
    // hand: the indicator turns positive, the mode stays until fmi2NewDiscreteStates.
    let mut me = me_at(&[], &[], 1.023);
    let n = M::STATES.len();
    let ei = M::EVENT_INDICATORS
        .iter()
        .position(|e| e.0 == "piston.extended")
        .unwrap();
    let mut z = vec![0.0; M::EVENT_INDICATORS.len()];
    assert_eq!(me.get_event_indicators(&mut z), Status::Ok);
    assert!(z[ei] < 0.0);
    let mut x = vec![0.0; n];
    assert_eq!(me.get_continuous_states(&mut x), Status::Ok);
    x[4] = 0.3 + 1e-6;
    assert_eq!(me.set_continuous_states(&x), Status::Ok);
    assert_eq!(me.get_event_indicators(&mut z), Status::Ok);
    assert!(z[ei] > 0.0, "the indicator has crossed");
    let mut dx = vec![0.0; n];
    assert_eq!(me.get_derivatives(&mut dx), Status::Ok);
    assert!(
        dx[4] > 0.1,
        "still sliding: modes are frozen in continuous time"
    );
    assert_eq!(me.enter_event_mode(), Status::Ok);
    let info = me.new_discrete_states().unwrap();
    assert!(info.values_of_continuous_states_changed);
    assert!(!info.new_discrete_states_needed && !info.next_event_time_defined);
    assert_eq!(me.get_continuous_states(&mut x), Status::Ok);
    assert_eq!((x[4], x[5]), (0.3, 0.0));
    // A second iteration changes nothing.
    assert!(
        !me.new_discrete_states()
            .unwrap()
            .values_of_continuous_states_changed
    );
    assert_eq!(me.get_derivatives(&mut dx), Status::Ok);
    assert_eq!((dx[4], dx[5]), (0.0, 0.0));
}

#[test]
fn a_master_stopping_exactly_on_the_stop_still_gets_the_switch() {
    // CVODE's root finder may return y = stroke to the last digit, where the indicator is 0
    // and "past the stop" is not yet true: the FMU switches all the same.
    let mut me = me_at(&[], &[], 1.023);
    let n = M::STATES.len();
    let mut x = vec![0.0; n];
    assert_eq!(me.get_continuous_states(&mut x), Status::Ok);
    x[4] = 0.3;
    assert_eq!(me.set_continuous_states(&x), Status::Ok);
    assert_eq!(me.enter_event_mode(), Status::Ok);
    assert!(
        me.new_discrete_states()
            .unwrap()
            .values_of_continuous_states_changed
    );
    assert_eq!(me.get_continuous_states(&mut x), Status::Ok);
    assert_eq!((x[4], x[5]), (0.3, 0.0), "held at the stop");
}
