//! Regression tests for what fuzzing the C ABI found (tests/fuzz.sh): each reproduces one
//! input that crashed, hung or broke an invariant, and runs under a watchdog so that a
//! regression fails instead of hanging the suite.

mod common;

use common::vr;
use servo_cylinder::fmi2::instance::Instance;
use servo_cylinder::fmi2::{Interface, Model, Status};
use servo_cylinder::ExportedModel as M;
use std::sync::mpsc;
use std::time::Duration;

/// Runs `f` on its own thread and fails if it takes longer than `limit`.
fn within<T: Send + 'static>(limit: Duration, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(limit)
        .unwrap_or_else(|_| panic!("did not finish within {limit:?}"))
}

fn instance(t0: f64, tol: f64, values: &[(&str, f64)]) -> (Instance<M>, Status) {
    let mut inst = common::instantiate(Interface::CoSimulation);
    assert_eq!(inst.setup_experiment(Some(tol), t0, None), Status::Ok);
    assert_eq!(inst.enter_initialization_mode(), Status::Ok);
    for (n, v) in values {
        assert_eq!(inst.set_real(&[vr(n)], &[*v]), Status::Ok, "{n} = {v}");
    }
    let s = inst.exit_initialization_mode();
    (inst, s)
}

#[test]
fn a_rejected_step_near_the_end_of_a_step_at_large_time_terminates() {
    let s = within(Duration::from_secs(60), || {
        let (mut inst, s) = instance(1e6, 1e-4, &[("F_ext", -9.76e8)]);
        assert_eq!(s, Status::Ok);
        inst.do_step(1e6, 1e-6)
    });
    assert!(matches!(s, Status::Ok | Status::Discard), "{s:?}");
}

#[test]
fn a_step_whose_end_time_overflows_or_does_not_advance_is_refused() {
    let (mut inst, s) = instance(1.7e308, 1e-4, &[]);
    assert_eq!(s, Status::Ok);
    assert_eq!(inst.do_step(1.7e308, 1e308), Status::Error);
    let (mut inst, _) = instance(1e6, 1e-4, &[]);
    assert_eq!(inst.do_step(1e6, 1e-20), Status::Error);
    // Refused before anything moved: a valid step still goes.
    assert_eq!(inst.do_step(1e6, 1e-3), Status::Ok);
}

#[test]
fn a_state_blob_whose_model_time_differs_from_its_instance_time_is_refused() {
    use servo_cylinder::fmi2::state_blob::fnv1a;
    let (mut inst, _) = instance(0.0, 1e-4, &[]);
    assert_eq!(inst.do_step(0.0, 0.02), Status::Ok);
    let blob = inst.save_state();
    assert!(inst.restore_state(&blob).is_ok());
    // The instance time sits after the envelope, the phase byte, the start time and the
    // optional stop time and tolerance; re-seal the checksum so only the gap is wrong.
    let token = M::INSTANTIATION_TOKEN.len();
    let at = 16 + token + 8 + 1 + 8 + 9 + 9;
    assert_eq!(blob[at..at + 8], 0.02f64.to_le_bytes());
    let mut bad = blob.clone();
    bad[at..at + 8].copy_from_slice(&0.03f64.to_le_bytes());
    let n = bad.len() - 8;
    let sum = fnv1a(&bad[..n]);
    bad[n..].copy_from_slice(&sum.to_le_bytes());
    let err = inst
        .restore_state(&bad)
        .expect_err("a time gap must be refused");
    assert!(err.contains("inconsistent"), "{err}");
    // Nothing was applied: the instance continues from 0.02 s.
    assert_eq!(inst.do_step(0.02, 0.01), Status::Ok);
}

#[test]
fn a_tank_pressure_above_the_relief_setting_does_not_make_the_supply_chatter() {
    // Fuzzing found 50 000 steps and 170 000 rejections per simulated second here, from a
    // relief flow that jumped where the supply pressure met the tank pressure.
    let mut sim = common::Sim::with_modes(&[("supply.model", 2)], &[("p_T", 3e7)], 1e-4);
    sim.run(1.0, 1e-2, |_| {});
    let stats = sim.stats();
    assert!(stats.steps + stats.rejected < 2_000, "{stats:?}");
    // The open relief passes its gradient times the drop to tank, and the supply volume
    // balances: pump = relief + valve.
    let (q_pump, q_relief, q_p) = (sim.get("q_pump"), sim.get("q_relief"), sim.get("q_P"));
    let dp = sim.get("p_supply") - 3e7;
    assert!(dp > 0.0, "{dp}");
    assert!(
        (q_relief - 1.25e-9 * dp).abs() < 1e-9 * q_relief,
        "{q_relief} at {dp} Pa"
    );
    let residual = q_pump - q_relief - q_p;
    assert!(
        residual.abs() < 1e-3 * q_pump,
        "{q_pump} - {q_relief} - {q_p}"
    );
}

fn pilot_operated(t0: f64) -> (Instance<M>, Status) {
    pilot_operated_with(t0, 1, 2000.0)
}

/// The pilot-operated valve from `t0` with drive `drive` (1 switching, 2 averaged) at `f_pwm`.
fn pilot_operated_with(t0: f64, drive: i32, f_pwm: f64) -> (Instance<M>, Status) {
    let mut inst = common::instantiate(Interface::CoSimulation);
    assert_eq!(inst.setup_experiment(Some(1e-5), t0, None), Status::Ok);
    assert_eq!(inst.enter_initialization_mode(), Status::Ok);
    let model = M::enum_variables()
        .iter()
        .find(|e| e.name == "valve.model")
        .expect("valve.model");
    let drive_vr = M::enum_variables()
        .iter()
        .find(|e| e.name == "valve.pilot.drive")
        .expect("valve.pilot.drive")
        .vr;
    assert_eq!(
        inst.set_integer(&[model.vr, drive_vr], &[5, drive]),
        Status::Ok
    );
    assert_eq!(
        inst.set_real(&[vr("valve.pilot.f_pwm")], &[f_pwm]),
        Status::Ok
    );
    let s = inst.exit_initialization_mode();
    (inst, s)
}

#[test]
fn a_pwm_drive_at_a_time_that_cannot_resolve_its_period_is_refused_not_looped() {
    // Fuzzing found fmi2ExitInitializationMode at t = 1e300 looping forever: the period
    // start advanced by additions that no longer changed it.
    let s = within(Duration::from_secs(20), || pilot_operated(1e300).1);
    assert_eq!(s, Status::Error);
}

#[test]
fn a_pwm_drive_started_late_runs_like_one_started_at_zero() {
    // The periods start at the start time: the same run shifted by 1000 s.
    let (y0, y1) = within(Duration::from_secs(60), || {
        let run = |t0: f64| {
            let (mut inst, s) = pilot_operated(t0);
            assert_eq!(s, Status::Ok);
            for k in 0..60 {
                assert_eq!(inst.do_step(t0 + k as f64 * 1e-3, 1e-3), Status::Ok);
            }
            let mut x = [0.0];
            assert_eq!(inst.get_real(&[vr("x_v")], &mut x), Status::Ok);
            x[0]
        };
        (run(0.0), run(1e3))
    });
    assert!(y0 > 1e-4, "the main spool moved: {y0}");
    assert!((y1 - y0).abs() < 1e-3 * y0, "{y0} vs {y1}");
}

#[test]
fn a_switching_pwm_drive_above_5_khz_is_refused_and_the_averaged_one_accepted() {
    // Fuzzing found 0.3 s of a 20 kHz switching drive taking 18 s under AddressSanitizer.
    assert_eq!(pilot_operated_with(0.0, 1, 2e4).1, Status::Error);
    assert_eq!(pilot_operated_with(0.0, 1, 5e3).1, Status::Ok);
    assert_eq!(pilot_operated_with(0.0, 2, 2e4).1, Status::Ok);
}

/// Accepted and rejected internal steps of the instance so far.
fn work(inst: &Instance<M>) -> u64 {
    let s = inst.model().expect("initialized").stats();
    s.steps + s.rejected
}

#[test]
fn a_step_of_1e6_s_at_rest_costs_what_a_1_ms_step_at_rest_costs() {
    // An independent fuzzer found one fmi2DoStep(0, 1e6) taking 164 s: time at rest was
    // integrated like any other.
    let at_rest = || {
        let (mut inst, s) = instance(0.0, 1e-6, &[]);
        assert_eq!(s, Status::Ok);
        for k in 0..5 {
            assert_eq!(inst.do_step(k as f64, 1.0), Status::Ok);
        }
        inst
    };
    let cost = |h: f64| {
        let mut inst = at_rest();
        let before = work(&inst);
        assert_eq!(inst.do_step(5.0, h), Status::Ok, "h = {h} s");
        work(&inst) - before
    };
    let (short, long) = (cost(1e-3), cost(1e6));
    assert!(long <= short.max(1), "1 ms: {short} steps, 1e6 s: {long}");
    // From the start, a step of 1e12 s costs no more than 10 s integrated in one step: the
    // transient into the end stop, then nothing.
    let from_start = |h: f64| {
        let (mut inst, _) = instance(0.0, 1e-6, &[]);
        assert_eq!(inst.do_step(0.0, h), Status::Ok, "h = {h} s");
        work(&inst)
    };
    let (ten, huge) = (from_start(10.0), from_start(1e12));
    assert!(huge <= ten, "10 s: {ten} steps, 1e12 s: {huge}");
}

#[test]
fn every_fmus_default_experiment_stays_well_within_the_do_step_work_bound() {
    use servo_cylinder::fmi2::instance::DO_STEP_WORK_BOUND;
    let mut fmus = vec![("ServoCylinder", **M::INSTANTIATION_TOKEN, 2.0)];
    fmus.extend(
        M::variants()
            .iter()
            .map(|v| (v.decl.model_name, v.token, v.decl.experiment.stop_time)),
    );
    for (name, token, stop) in fmus {
        // In fmpy's default 500 output steps, and in one step.
        for n in [500, 1] {
            let mut inst = Instance::<M>::new(Interface::CoSimulation, &token, None, None, false)
                .map_err(|e| e.1)
                .expect("instantiate");
            assert_eq!(inst.setup_experiment(None, 0.0, Some(stop)), Status::Ok);
            assert_eq!(inst.enter_initialization_mode(), Status::Ok);
            assert_eq!(inst.exit_initialization_mode(), Status::Ok);
            let h = stop / n as f64;
            let mut most = 0;
            for k in 0..n {
                assert_eq!(
                    inst.do_step(k as f64 * h, h),
                    Status::Ok,
                    "{name}, {n} steps"
                );
                most = most.max(inst.model().expect("initialized").solver.attempts);
            }
            println!("{name}: {n} steps of {h} s, at most {most} step attempts in one");
            let margin = if n == 1 { 1 } else { 100 };
            assert!(
                most * margin < DO_STEP_WORK_BOUND,
                "{name}, {n} steps: {most}"
            );
        }
    }
}
