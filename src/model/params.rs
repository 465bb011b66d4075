//! The model's parameters, read from the variable values and checked against each other
//! (each value is already within its own min/max when it gets here).

use super::variables::{
    controlmode, loadcausality, pwmdrive, supplymodel, valvemodel, valveparameterisation, vr,
    vr_enum,
};
use crate::components::chamber::Fluid;
use crate::components::controller::{Feedforward, Pid, ReferenceFilter};
use crate::components::friction::Friction;
use crate::components::orifice::Orifice;
use crate::components::piston::Piston;
use crate::components::pump::{Compensator, Pump};
use crate::components::relief_valve::ReliefValve;
use crate::components::spool_dynamics::SpoolDynamics;
use crate::components::spool_valve::SpoolValve;
use crate::components::valves::datasheet::{Datasheet, Design};
use crate::components::valves::ehsv::Ehsv;
use crate::components::valves::pilot_operated::valve::PilotOperatedValve;
use crate::components::valves::proportional::ProportionalValve;
use crate::components::valves::solenoid_valve::SolenoidValve;

/// Highest PWM frequency \[Hz\] of the switching drive: its events bound the cost of a step.
pub const MAX_SWITCHING_PWM_HZ: f64 = 5000.0;

/// What feeds port P.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Supply {
    IdealSource,
    FixedPump,
    CompensatedPump,
}

/// Where the valve command comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    OpenLoop,
    PidFeedforward,
    PiSpool,
}

/// Which member of the valve family drives the cylinder (`valve.model`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ValveKind {
    IdealServo,
    Proportional,
    Solenoid,
    Ehsv,
    PilotOperated,
}

#[derive(Clone, Copy, Debug)]
pub struct Params {
    pub valve_kind: ValveKind,
    /// The members of the valve family as the parameters give them (each with its modes at
    /// rest); the one of `valve_kind` moves, the others only lend their state scales.
    pub proportional: ProportionalValve,
    pub solenoid: SolenoidValve,
    pub ehsv: Ehsv,
    pub pilot: PilotOperatedValve,
    /// The external model imposes the rod motion (y_in, v_in) instead of a force.
    pub motion_input: bool,
    pub supply: Supply,
    pub control: Control,
    pub pump: Pump,
    pub compensator: Compensator,
    pub relief: ReliefValve,
    /// Supply volume \[m³\] and its initial pressure \[Pa\].
    pub v_supply: f64,
    /// Load spring to ground [N/m], relaxed at y = 0.
    pub k_load: f64,
    pub p_supply_start: f64,
    pub pid: Pid,
    pub feedforward: Feedforward,
    /// Weight of the feedforward \[1\].
    pub ff_gain: f64,
    pub filter: ReferenceFilter,
    /// PI on the spool demand: [m/m], [m/(m·s)].
    pub kp_spool: f64,
    pub ki_spool: f64,
    pub valve: SpoolValve,
    pub spool: SpoolDynamics,
    pub piston: Piston,
    pub fluid: Fluid,
    /// Piston areas \[m²\]: cap side A, rod side B.
    pub a_a: f64,
    pub a_b: f64,
    /// Chamber volumes at their smallest \[m³\].
    pub v_a0: f64,
    pub v_b0: f64,
    /// Internal leakage coefficient [m³/(s·Pa)].
    pub c_leak: f64,
    pub y_start: f64,
    pub p_a_start: f64,
    pub p_b_start: f64,
}

impl Params {
    pub fn from_values(r: &[f64], e: &[i32]) -> Result<Self, String> {
        let supply = match e[vr_enum::SUPPLY_MODEL] {
            supplymodel::FIXED_PUMP => Supply::FixedPump,
            supplymodel::COMPENSATED_PUMP => Supply::CompensatedPump,
            _ => Supply::IdealSource,
        };
        let control = match e[vr_enum::CONTROL_MODE] {
            controlmode::PID_FEEDFORWARD => Control::PidFeedforward,
            controlmode::PI_SPOOL => Control::PiSpool,
            _ => Control::OpenLoop,
        };
        let valve_kind = match e[vr_enum::VALVE_MODEL] {
            valvemodel::PROPORTIONAL => ValveKind::Proportional,
            valvemodel::SOLENOID => ValveKind::Solenoid,
            valvemodel::EHSV => ValveKind::Ehsv,
            valvemodel::PILOT_OPERATED => ValveKind::PilotOperated,
            _ => ValveKind::IdealServo,
        };
        let (cd, rho, x_max) = (r[vr::VALVE_CD], r[vr::FLUID_RHO], r[vr::VALVE_X_MAX]);
        let orifice = Orifice {
            cd,
            lambda_crit: r[vr::VALVE_LAMBDA_CRIT],
            rho,
            nu: r[vr::FLUID_NU],
        };
        let mut valve = SpoolValve {
            w_a: r[vr::VALVE_W_A],
            w_b: r[vr::VALVE_W_B],
            overlap_pa: r[vr::VALVE_OVERLAP_PA],
            overlap_at: r[vr::VALVE_OVERLAP_AT],
            overlap_pb: r[vr::VALVE_OVERLAP_PB],
            overlap_bt: r[vr::VALVE_OVERLAP_BT],
            c_r: r[vr::VALVE_C_R],
            orifice,
        };
        let mut spool = SpoolDynamics {
            omega: r[vr::VALVE_OMEGA],
            zeta: r[vr::VALVE_ZETA],
            x_max,
        };
        if e[vr_enum::VALVE_PARAMETERISATION] == valveparameterisation::DATASHEET {
            let sheet = Datasheet {
                q_nom: r[vr::VALVE_Q_NOM],
                dp_nom: r[vr::VALVE_DP_NOM],
                q_leak: r[vr::VALVE_Q_LEAK],
                p_leak: r[vr::VALVE_P_LEAK],
                f_90: r[vr::VALVE_F_90],
                f_3db: r[vr::VALVE_F_3DB],
                // Not used: the command u is already normalised.
                i_rated: 1.0,
            };
            let design = Design {
                x_max,
                width_ratio: r[vr::CYLINDER_A_B] / r[vr::CYLINDER_A_A],
                orifice,
            };
            let (v, s) = sheet
                .to_geometry(&design)
                .map_err(|m| format!("valve.parameterisation = datasheet: {m}"))?;
            // The datasheet describes a critical-centre valve: its laps stay the geometric ones.
            (valve.w_a, valve.w_b, valve.c_r) = (v.w_a, v.w_b, v.c_r);
            spool = s;
        }
        let u_eps = r[vr::VALVE_PROPORTIONAL_U_EPS];
        let proportional = ProportionalValve::new(
            valve,
            spool,
            r[vr::VALVE_PROPORTIONAL_DEADBAND],
            (u_eps > 0.0).then_some(u_eps),
        );
        // The physical members keep their component defaults except for the figures exposed
        // as parameters; every edge sees the FMU's fluid.
        let fluid_edge = |o: Orifice| Orifice {
            rho,
            nu: r[vr::FLUID_NU],
            ..o
        };
        let mut solenoid = SolenoidValve::default();
        solenoid.stage.orifice = fluid_edge(solenoid.stage.orifice);
        let w = r[vr::VALVE_SOLENOID_W];
        (solenoid.stage.w_a, solenoid.stage.w_b) = (w, w);
        solenoid.solenoid.r_coil = r[vr::VALVE_SOLENOID_R];
        solenoid.solenoid.l_coil = r[vr::VALVE_SOLENOID_L];
        solenoid.solenoid.turns = r[vr::VALVE_SOLENOID_N];
        solenoid.solenoid.area = r[vr::VALVE_SOLENOID_A];
        solenoid.solenoid.g0 = r[vr::VALVE_SOLENOID_G0];
        solenoid.v_max = r[vr::VALVE_SOLENOID_V_MAX];
        solenoid.drive = crate::components::valves::solenoid_valve::Drive::BiSolenoid {
            v_bias: r[vr::VALVE_SOLENOID_V_BIAS],
        };
        solenoid.mass = r[vr::VALVE_SOLENOID_M];
        solenoid.k_s = r[vr::VALVE_SOLENOID_K_S];
        solenoid.b = r[vr::VALVE_SOLENOID_B];
        solenoid.x_max = r[vr::VALVE_SOLENOID_X_MAX];
        let mut ehsv = Ehsv::default();
        ehsv.pilot.orifice = fluid_edge(ehsv.pilot.orifice);
        ehsv.pilot.beta = r[vr::FLUID_BETA];
        ehsv.stage.orifice = fluid_edge(ehsv.stage.orifice);
        let w = r[vr::VALVE_EHSV_W];
        (ehsv.stage.w_a, ehsv.stage.w_b) = (w, w);
        ehsv.motor.i_rated = r[vr::VALVE_EHSV_I_RATED];
        ehsv.motor.k_i = r[vr::VALVE_EHSV_K_I];
        ehsv.motor.k_m = r[vr::VALVE_EHSV_K_M];
        ehsv.motor.k_a = r[vr::VALVE_EHSV_K_A];
        ehsv.motor.j_a = r[vr::VALVE_EHSV_J_A];
        ehsv.motor.b_a = r[vr::VALVE_EHSV_B_A];
        ehsv.spool.k_s = r[vr::VALVE_EHSV_K_S];
        ehsv.spool.m_s = r[vr::VALVE_EHSV_M_S];
        ehsv.spool.b_s = r[vr::VALVE_EHSV_B_S];
        ehsv.spool.x_max = r[vr::VALVE_EHSV_X_MAX];
        let mut pilot = PilotOperatedValve::default();
        pilot.pilot.orifice = fluid_edge(pilot.pilot.orifice);
        pilot.pilot.p_supply = r[vr::VALVE_PILOT_P_PILOT];
        pilot.main.stage.orifice = fluid_edge(pilot.main.stage.orifice);
        let (w, lap) = (r[vr::VALVE_PILOT_W], r[vr::VALVE_PILOT_OVERLAP]);
        pilot.main.stage = SpoolValve {
            w_a: w,
            w_b: w,
            overlap_pa: lap,
            overlap_at: lap,
            overlap_pb: lap,
            overlap_bt: lap,
            ..pilot.main.stage
        };
        pilot.main.x_max = r[vr::VALVE_PILOT_X_MAX];
        for drive in [&mut pilot.drive_a, &mut pilot.drive_b] {
            drive.pwm.f_p = r[vr::VALVE_PILOT_F_PWM];
            drive.pwm.u_s = r[vr::VALVE_PILOT_U_S];
            drive.averaged = e[vr_enum::VALVE_PILOT_DRIVE] == pwmdrive::AVERAGED;
        }
        let f_pwm = r[vr::VALVE_PILOT_F_PWM];
        if e[vr_enum::VALVE_MODEL] == valvemodel::PILOT_OPERATED
            && !pilot.drive_a.averaged
            && f_pwm > MAX_SWITCHING_PWM_HZ
        {
            return Err(format!(
                "valve.pilot.f_pwm = {f_pwm} Hz with valve.pilot.drive = switching: at most \
                 {MAX_SWITCHING_PWM_HZ} Hz (every period is two located events); above that \
                 the current ripple is small and valve.pilot.drive = averaged is the model"
            ));
        }
        // Seed 000 valve gains: Q = C_v u sqrt(Δp) with C_v = C_d w x_max sqrt(2/ρ).
        let cv = |w: f64| cd * w * x_max * (2.0 / rho).sqrt();
        let p = Params {
            motion_input: e[vr_enum::LOAD_CAUSALITY] == loadcausality::MOTION_INPUT,
            supply,
            control,
            pump: Pump {
                displacement: r[vr::PUMP_D],
                speed: r[vr::PUMP_N],
                c_leak: r[vr::PUMP_C_LEAK],
            },
            compensator: Compensator {
                p_cut_in: r[vr::PUMP_P_CUT_IN],
                p_cut_off: r[vr::PUMP_P_CUT_OFF],
                tau: r[vr::PUMP_TAU],
            },
            relief: ReliefValve {
                p_crack: r[vr::RELIEF_P_CRACK],
                gradient: r[vr::RELIEF_K],
                tau: r[vr::RELIEF_TAU],
            },
            v_supply: r[vr::SUPPLY_V],
            k_load: r[vr::LOAD_K],
            p_supply_start: r[vr::SUPPLY_P_START],
            pid: Pid {
                kp: r[vr::CONTROL_KP],
                ki: r[vr::CONTROL_KI],
                kd: r[vr::CONTROL_KD],
            },
            feedforward: Feedforward {
                a_a: r[vr::CYLINDER_A_A],
                a_b: r[vr::CYLINDER_A_B],
                cv_a: cv(valve.w_a),
                cv_b: cv(valve.w_b),
                m: r[vr::CONTROL_FF_M],
                b: r[vr::CONTROL_FF_B],
                f0: r[vr::CONTROL_FF_F0],
            },
            ff_gain: r[vr::CONTROL_FF_GAIN],
            filter: ReferenceFilter {
                omega: r[vr::CONTROL_OMEGA_REF],
            },
            kp_spool: r[vr::CONTROL_KP_SPOOL],
            ki_spool: r[vr::CONTROL_KI_SPOOL],
            valve,
            spool,
            valve_kind,
            proportional,
            solenoid,
            ehsv,
            pilot,
            piston: Piston {
                mass: r[vr::LOAD_M],
                stroke: r[vr::CYLINDER_STROKE],
                friction: Friction {
                    f_s: r[vr::FRICTION_F_S],
                    f_c: r[vr::FRICTION_F_C],
                    v_s: r[vr::FRICTION_V_S],
                    b: r[vr::FRICTION_B],
                },
            },
            fluid: Fluid {
                beta: r[vr::FLUID_BETA],
                air_fraction: r[vr::FLUID_AIR_FRACTION],
            },
            a_a: r[vr::CYLINDER_A_A],
            a_b: r[vr::CYLINDER_A_B],
            v_a0: r[vr::CYLINDER_V_A0],
            v_b0: r[vr::CYLINDER_V_B0],
            c_leak: r[vr::CYLINDER_C_LEAK],
            y_start: r[vr::CYLINDER_Y_START],
            p_a_start: r[vr::CYLINDER_P_A_START],
            p_b_start: r[vr::CYLINDER_P_B_START],
        };
        let x_max = p.spool.x_max;
        for (name, lap) in [
            ("valve.overlap_PA", p.valve.overlap_pa),
            ("valve.overlap_AT", p.valve.overlap_at),
            ("valve.overlap_PB", p.valve.overlap_pb),
            ("valve.overlap_BT", p.valve.overlap_bt),
        ] {
            if lap.abs() >= x_max {
                return Err(format!(
                    "{name} = {lap} m must be smaller in magnitude than valve.x_max = {x_max} m (an overlap that large never opens, an underlap that large never closes)"
                ));
            }
        }
        if p.solenoid.x_max >= p.solenoid.solenoid.g0 {
            return Err(format!(
                "valve.solenoid.x_max = {} m must lie below valve.solenoid.g0 = {} m (the armature would close its air gap)",
                p.solenoid.x_max, p.solenoid.solenoid.g0
            ));
        }
        if p.ehsv.motor.k_m >= p.ehsv.motor.k_a {
            return Err(format!(
                "valve.ehsv.K_m = {} N.m/rad must stay below valve.ehsv.K_a = {} N.m/rad (else the armature has no stable null)",
                p.ehsv.motor.k_m, p.ehsv.motor.k_a
            ));
        }
        if p.pilot.main.stage.overlap_pa >= p.pilot.main.x_max {
            return Err(format!(
                "valve.pilot.overlap = {} m must be smaller than valve.pilot.x_max = {} m (the main stage would never open)",
                p.pilot.main.stage.overlap_pa, p.pilot.main.x_max
            ));
        }
        let stroke = p.piston.stroke;
        if p.y_start > stroke {
            return Err(format!(
                "cylinder.y_start = {} m lies beyond cylinder.stroke = {stroke} m",
                p.y_start
            ));
        }
        let f = p.piston.friction;
        if f.f_c > f.f_s {
            return Err(format!(
                "friction.F_c = {} N exceeds friction.F_s = {} N; the Tustin law needs Coulomb friction at most the breakaway level",
                f.f_c, f.f_s
            ));
        }
        if p.supply == Supply::CompensatedPump && p.compensator.p_cut_off <= p.compensator.p_cut_in
        {
            return Err(format!(
                "pump.p_cut_off = {} Pa must lie above pump.p_cut_in = {} Pa",
                p.compensator.p_cut_off, p.compensator.p_cut_in
            ));
        }
        Ok(p)
    }
}
