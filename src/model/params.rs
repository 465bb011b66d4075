//! The model's parameters, read from the variable values and checked against each other
//! (each value is already within its own min/max when it gets here).

use super::variables::{controlmode, loadcausality, supplymodel, vr, vr_enum};
use crate::components::chamber::Fluid;
use crate::components::controller::{Feedforward, Pid, ReferenceFilter};
use crate::components::friction::Friction;
use crate::components::orifice::Orifice;
use crate::components::piston::Piston;
use crate::components::pump::{Compensator, Pump};
use crate::components::relief_valve::ReliefValve;
use crate::components::spool_dynamics::SpoolDynamics;
use crate::components::spool_valve::SpoolValve;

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

#[derive(Clone, Copy, Debug)]
pub struct Params {
    /// The external model imposes the rod motion (y_in, v_in) instead of a force.
    pub motion_input: bool,
    pub supply: Supply,
    pub control: Control,
    pub pump: Pump,
    pub compensator: Compensator,
    pub relief: ReliefValve,
    /// Supply volume [m³] and its initial pressure [Pa].
    pub v_supply: f64,
    /// Load spring to ground [N/m], relaxed at y = 0.
    pub k_load: f64,
    pub p_supply_start: f64,
    pub pid: Pid,
    pub feedforward: Feedforward,
    /// Weight of the feedforward [1].
    pub ff_gain: f64,
    pub filter: ReferenceFilter,
    /// PI on the spool demand: [m/m], [m/(m·s)].
    pub kp_spool: f64,
    pub ki_spool: f64,
    pub valve: SpoolValve,
    pub spool: SpoolDynamics,
    pub piston: Piston,
    pub fluid: Fluid,
    /// Piston areas [m²]: cap side A, rod side B.
    pub a_a: f64,
    pub a_b: f64,
    /// Chamber volumes at their smallest [m³].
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
        let (cd, rho, x_max) = (r[vr::VALVE_CD], r[vr::FLUID_RHO], r[vr::VALVE_X_MAX]);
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
                cv_a: cv(r[vr::VALVE_W_A]),
                cv_b: cv(r[vr::VALVE_W_B]),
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
            valve: SpoolValve {
                w_a: r[vr::VALVE_W_A],
                w_b: r[vr::VALVE_W_B],
                overlap_pa: r[vr::VALVE_OVERLAP_PA],
                overlap_at: r[vr::VALVE_OVERLAP_AT],
                overlap_pb: r[vr::VALVE_OVERLAP_PB],
                overlap_bt: r[vr::VALVE_OVERLAP_BT],
                c_r: r[vr::VALVE_C_R],
                orifice: Orifice {
                    cd: r[vr::VALVE_CD],
                    lambda_crit: r[vr::VALVE_LAMBDA_CRIT],
                    rho: r[vr::FLUID_RHO],
                    nu: r[vr::FLUID_NU],
                },
            },
            spool: SpoolDynamics {
                omega: r[vr::VALVE_OMEGA],
                zeta: r[vr::VALVE_ZETA],
                x_max: r[vr::VALVE_X_MAX],
            },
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
