//! The valve family through the FMU: each `valve.model` steps its command and settles
//! where the member's static analysis says, the datasheet parameterisation reproduces the
//! geometric valve and the rated-flow law, and an FMU state of the PWM-driven valve restores
//! bit-identically. Run with `--nocapture` for the measured figures.

mod common;

use common::Sim;
use servo_cylinder::components::valves::ehsv::Ehsv;
use servo_cylinder::components::valves::solenoid_valve::SolenoidValve;
use servo_cylinder::components::valves::Ports;
use servo_cylinder::fmi2::Status;

const IDEAL_SERVO: i32 = 1;
const PROPORTIONAL: i32 = 2;
const SOLENOID: i32 = 3;
const EHSV: i32 = 4;
const PILOT_OPERATED: i32 = 5;
const DATASHEET: i32 = 2;

/// The piston held at its extended stop by chamber A (y_start = stroke, command opening P→A):
/// the flows die out, p_A rises to supply and p_B falls to tank, and the valve settles on
/// known port pressures.
fn blocked(model: i32, u: f64, tol: f64) -> Sim {
    Sim::with_modes(
        &[("valve.model", model)],
        &[("u", u), ("cylinder.y_start", 0.3)],
        tol,
    )
}

fn ports(s: &mut Sim) -> Ports {
    Ports {
        p_s: s.get("p_supply"),
        p_t: s.get("p_T"),
        p_a: s.get("p_A"),
        p_b: s.get("p_B"),
    }
}

#[test]
fn ideal_servo_datasheet_reproduces_the_geometric_valve_and_the_rated_flow_law() {
    // The datasheet of the geometric default valve (datasheet.rs converts): the FMU built from
    // it follows the geometric FMU.
    use servo_cylinder::components::orifice::Orifice;
    use servo_cylinder::components::spool_dynamics::SpoolDynamics;
    use servo_cylinder::components::spool_valve::SpoolValve;
    use servo_cylinder::components::valves::datasheet::Datasheet;
    let orifice = Orifice {
        cd: 0.61,
        lambda_crit: 100.0,
        rho: 870.0,
        nu: 4.6e-5,
    };
    let w_a = 0.012;
    let geometric = SpoolValve {
        w_a,
        w_b: w_a * 2.099e-3 / 3.117e-3,
        overlap_pa: 0.0,
        overlap_at: 0.0,
        overlap_pb: 0.0,
        overlap_bt: 0.0,
        c_r: 3e-6,
        orifice,
    };
    let spool = SpoolDynamics {
        omega: 500.0,
        zeta: 0.7,
        x_max: 1e-3,
    };
    let sheet = Datasheet::from_geometry(&geometric, &spool, 70e5, 210e5, 1.0);
    let geo_values = [("valve.w_B", geometric.w_b)];
    let sheet_values = [
        ("valve.Q_nom", sheet.q_nom),
        ("valve.dp_nom", sheet.dp_nom),
        ("valve.Q_leak", sheet.q_leak),
        ("valve.p_leak", sheet.p_leak),
        ("valve.f_90", sheet.f_90),
        ("valve.f_3dB", sheet.f_3db),
    ];
    let mut geo = Sim::new(&geo_values, 1e-8);
    let mut ds = Sim::with_modes(
        &[("valve.parameterisation", DATASHEET)],
        &sheet_values,
        1e-8,
    );
    let mut worst: f64 = 0.0;
    for k in 1..=500 {
        let t = k as f64 * 1e-3;
        for s in [&mut geo, &mut ds] {
            assert_eq!(s.inst.do_step(t - 1e-3, 1e-3), Status::Ok);
        }
        worst = worst.max((geo.get("y") - ds.get("y")).abs() / 0.3);
    }
    eprintln!("datasheet of the geometric valve: max |dy|/stroke over 0.5 s = {worst:.2e}");
    assert!(worst < 1e-8, "{worst:e}");

    // The rated-flow law at full command, through the FMU: Q = Q_N sqrt(dp / (dp_N/2)) on the
    // P->A land, at the drops that three loads make while the piston extends.
    let q_nom = 38.0 / 60_000.0;
    for f_ext in [0.0, 10e3, 30e3] {
        let mut s = Sim::with_modes(
            &[("valve.parameterisation", DATASHEET)],
            &[("u", 1.0), ("F_ext", f_ext), ("valve.Q_nom", q_nom)],
            1e-8,
        );
        s.run(0.3, 1e-3, |_| {});
        assert_eq!(s.get("x_v"), 1e-3, "the spool rests on its stop");
        let dp = s.get("p_S") - s.get("p_A");
        let law = q_nom * (dp / 35e5).sqrt();
        let q_a = s.get("q_A");
        eprintln!(
            "F_ext {f_ext} N: p_S - p_A = {:.1} bar, q_A = {:.3} L/min, law {:.3} L/min ({:+.2e})",
            dp * 1e-5,
            q_a * 6e4,
            law * 6e4,
            q_a / law - 1.0
        );
        assert!((q_a / law - 1.0).abs() < 1e-2, "{q_a} vs {law}");
    }
}

#[test]
fn proportional_valve_passes_nothing_inside_its_deadband_and_acts_as_the_servovalve_past_it() {
    let run = |model: i32, u: f64| {
        let mut s = Sim::with_modes(&[("valve.model", model)], &[("u", u)], 1e-8);
        s.run(0.4, 1e-3, |_| {});
        (s.get("x_v"), s.get("v"), s.get("y"))
    };
    // Inside the deadband (0.12) the spool follows u but every edge stays overlapped: the
    // piston moves by leakage only.
    let (x_in, v_in, _) = run(PROPORTIONAL, 0.1);
    let (_, v_ideal, _) = run(IDEAL_SERVO, 0.1);
    eprintln!("u = 0.1: x_v {x_in:.4e} m, v {v_in:.3e} m/s (servovalve {v_ideal:.3e} m/s)");
    assert!((x_in - 0.1e-3).abs() < 1e-9);
    assert!(v_in.abs() < 1e-2 * v_ideal.abs(), "{v_in} vs {v_ideal}");
    // Past it the opening is (u - d) x_max: the servovalve at u - d moves the piston alike
    // (the closed edges leak a little differently).
    let (x_p, v_p, _) = run(PROPORTIONAL, 0.5);
    let (_, v_s, _) = run(IDEAL_SERVO, 0.38);
    eprintln!("u = 0.5: x_v {x_p:.4e} m, v {v_p:.4} m/s; servovalve at 0.38: {v_s:.4} m/s");
    assert!((x_p - 0.5e-3).abs() < 1e-9);
    assert!((v_p / v_s - 1.0).abs() < 1e-2, "{v_p} vs {v_s}");
}

#[test]
fn solenoid_valve_settles_at_its_static_position() {
    let u = 0.2;
    let mut s = blocked(SOLENOID, u, 1e-8);
    s.run(0.5, 1e-3, |_| {});
    let v = SolenoidValve::default();
    let ports = ports(&mut s);
    let x_static = v.static_position(u, &ports);
    let (i1, i2) = v.steady_currents(u);
    let x_v = s.get("x_v");
    eprintln!(
        "solenoid u = {u}: x_v {x_v:.6e} m, static {x_static:.6e} m; i {:.4}/{:.4} A vs {i1}/{i2} A; p_A {:.1} bar",
        s.get("i_coil_a"),
        s.get("i_coil_b"),
        ports.p_a * 1e-5
    );
    assert!((x_v / x_static - 1.0).abs() < 1e-5, "{x_v} vs {x_static}");
    assert!((s.get("i_coil_a") / i1 - 1.0).abs() < 1e-6);
    assert!((s.get("i_coil_b") / i2 - 1.0).abs() < 1e-6);
}

#[test]
fn ehsv_spools_settle_at_their_pilot_pressure_equilibrium() {
    let u = 0.5;
    let mut s = blocked(EHSV, u, 1e-8);
    // A small valve: chamber A needs ~0.3 s to reach supply pressure.
    s.run(0.6, 1e-3, |_| {});
    let v = Ehsv::default();
    let (p_a, p_b) = (s.get("ehsv.p_a"), s.get("ehsv.p_b"));
    // No flow through the open edges (the piston is held): x = a_s (P_a - P_b) / (2 k_s).
    let x_eq = v.spool.a_s * (p_a - p_b) / (2.0 * v.spool.k_s);
    let (x_a, x_b) = (s.get("x_v"), s.get("ehsv.x_B"));
    eprintln!(
        "ehsv u = {u}: x_a {x_a:.6e}, x_b {x_b:.6e} m, equilibrium {x_eq:.6e} m; flapper {:.3e} m, i {:.3e} A",
        s.get("x_pilot"),
        s.get("i_coil_a")
    );
    assert!(x_eq > 0.0);
    assert!((x_a / x_eq - 1.0).abs() < 1e-3, "{x_a} vs {x_eq}");
    assert!((x_b / x_eq - 1.0).abs() < 1e-3, "{x_b} vs {x_eq}");
    assert_eq!(s.get("i_coil_a"), u * v.motor.i_rated);
}

#[test]
fn pilot_operated_valve_holds_the_demanded_main_spool_position() {
    let u = 0.5;
    let mut s = blocked(PILOT_OPERATED, u, 1e-6);
    let mut hold = Vec::new();
    let wall = std::time::Instant::now();
    s.run(0.3, 1e-3, |s| {
        if s.t > 0.15 {
            hold.push(s.get("x_v"));
        }
    });
    let mean = hold.iter().sum::<f64>() / hold.len() as f64;
    let band = hold.iter().cloned().fold(f64::MIN, f64::max)
        - hold.iter().cloned().fold(f64::MAX, f64::min);
    let x_max = 3e-3;
    eprintln!(
        "pilot-operated u = {u}: mean x_m {mean:.4e} m (demand {:.4e}), band {:.2} % of stroke; {} steps, {:.0} ms",
        u * x_max,
        band / x_max * 100.0,
        s.stats().steps,
        wall.elapsed().as_secs_f64() * 1e3
    );
    assert!((mean - u * x_max).abs() < 0.02 * x_max, "{mean}");
    // The holding current parks the pilot in its dead zone and the integral only trims, so the
    // main spool holds still (0.18 % of its stroke here; without the feedforward the dead zone
    // and a fast integral made it hunt over ~6 %, C47 of tests/pilot_valve.rs).
    assert!(band < 0.005 * x_max, "{band}");
}

#[test]
fn averaged_pwm_drive_holds_where_the_switching_drive_does_at_a_fraction_of_the_cost() {
    let run = |drive: i32| {
        let mut s = Sim::with_modes(
            &[
                ("valve.model", PILOT_OPERATED),
                ("valve.pilot.drive", drive),
            ],
            &[("u", 0.5), ("cylinder.y_start", 0.3)],
            1e-6,
        );
        let (mut x_m, mut i_a, mut x_p) = (Vec::new(), Vec::new(), Vec::new());
        let wall = std::time::Instant::now();
        s.run(0.3, 1e-3, |s| {
            if s.t > 0.15 {
                x_m.push(s.get("x_v"));
                i_a.push(s.get("i_coil_a"));
                x_p.push(s.get("x_pilot"));
            }
        });
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (stats, ms) = (s.stats(), wall.elapsed().as_secs_f64() * 1e3);
        let m = (mean(&x_m), mean(&i_a), mean(&x_p));
        (m, stats.steps, stats.events, ms)
    };
    let ((x_sw, i_sw, p_sw), steps_sw, ev_sw, ms_sw) = run(1);
    let ((x_av, i_av, p_av), steps_av, ev_av, ms_av) = run(2);
    eprintln!(
        "holding u = 0.5 over 0.15-0.3 s, switching: mean x_m {x_sw:.4e} m, x_p {p_sw:.4e} m, i_a {i_sw:.4} A, {steps_sw} steps, {ev_sw} events, {ms_sw:.0} ms; averaged: {x_av:.4e} m, {p_av:.4e} m, {i_av:.4} A, {steps_av} steps, {ev_av} events, {ms_av:.0} ms"
    );
    let (x_max, x_p_max) = (3e-3, 2e-3);
    assert!((x_av - 0.5 * x_max).abs() < 0.02 * x_max, "{x_av}");
    assert!((x_av - x_sw).abs() < 0.02 * x_max, "{x_av} vs {x_sw}");
    assert!((p_av - p_sw).abs() < 0.05 * x_p_max, "{p_av} vs {p_sw}");
    // The switching current is sampled at the 1 ms points, which are period starts of the
    // 2 kHz PWM, and the two holds are still settling towards the same pilot position: the
    // currents agree within a few % (3.4 % over the window, 1.3 % once both settle).
    assert!((i_av / i_sw - 1.0).abs() < 0.05, "{i_av} vs {i_sw}");
    assert!(steps_av * 4 < steps_sw, "{steps_av} vs {steps_sw}");
}

#[test]
fn pilot_operated_fmu_state_restores_the_pwm_phase_bit_identically() {
    let mut s = blocked(PILOT_OPERATED, 0.5, 1e-6);
    s.run(0.0303, 1e-4, |_| {});
    let blob = s.inst.save_state();
    let t0 = s.t;
    let mut first = Vec::new();
    s.run(t0 + 0.01, 1e-4, |s| first.push(s.get("x_pilot").to_bits()));
    s.inst.restore_state(&blob).expect("restore");
    s.t = t0;
    let mut again = Vec::new();
    s.run(t0 + 0.01, 1e-4, |s| again.push(s.get("x_pilot").to_bits()));
    assert_eq!(first, again);
}

#[test]
fn a_variant_guid_presets_its_valve_model() {
    use servo_cylinder::fmi2::instance::Instance;
    use servo_cylinder::fmi2::{Interface, Model};
    use servo_cylinder::ExportedModel as M;
    let valve_model = M::enum_variables()
        .iter()
        .find(|e| e.name == "valve.model")
        .expect("valve.model")
        .vr;
    let names: Vec<_> = M::variants().iter().map(|v| v.decl.model_name).collect();
    assert_eq!(
        names,
        [
            "ServoCylinder_IdealServo",
            "ServoCylinder_Proportional",
            "ServoCylinder_Solenoid",
            "ServoCylinder_EHSV",
            "ServoCylinder_PilotOperated"
        ]
    );
    for (v, item) in
        M::variants()
            .iter()
            .zip([IDEAL_SERVO, PROPORTIONAL, SOLENOID, EHSV, PILOT_OPERATED])
    {
        let mut inst = Instance::<M>::new(Interface::CoSimulation, &v.token, None, None, false)
            .map_err(|e| e.1)
            .expect("variant");
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        let mut k = [0];
        assert_eq!(inst.get_integer(&[valve_model], &mut k), Status::Ok);
        assert_eq!(k[0], item, "{}", v.decl.model_name);
        let md = servo_cylinder::model::variables::model_description(Some(&v.decl)).unwrap();
        assert_eq!(md.guid, v.token.as_str());
        assert!(md
            .model_variables
            .variables
            .iter()
            .all(|x| x.name != "valve.model"));
    }
    // The full FMU's GUID leaves the default (ideal_servo).
    let mut inst = common::instantiate(Interface::CoSimulation);
    assert_eq!(inst.enter_initialization_mode(), Status::Ok);
    let mut k = [0];
    assert_eq!(inst.get_integer(&[valve_model], &mut k), Status::Ok);
    assert_eq!(k[0], IDEAL_SERVO);
}

#[test]
fn the_averaged_pilot_drive_at_a_tight_tolerance_does_not_chatter_at_zero_duty() {
    // The averaged drive's mean voltage jumped by t_d·f_p (5.2 % of the duty) where a current
    // PI's duty crossed 0; settling there, the integrator chattered on the jump (steps of
    // 5e-8 s) until the step budget ran out at t = 0.041 s at rtol 1e-8.
    let mut s = Sim::with_modes(
        &[("valve.model", PILOT_OPERATED), ("valve.pilot.drive", 2)],
        &[],
        1e-8,
    );
    s.run(0.1, 1e-3, |_| {});
    let st = s.stats();
    println!("averaged drive, rtol 1e-8, 0.1 s: {st:?}");
    assert!(st.steps < 20_000 && st.rejected < 5_000, "{st:?}");
}
