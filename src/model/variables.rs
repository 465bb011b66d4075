//! The servo model's interface, collected from the declarations on the fields that hold each
//! variable (inputs and outputs in `super`, parameters in [`super::params::Params`] and its
//! components), plus its continuous states and event indicators, declared here beside the
//! index constants the equations use. Built once, on first use.

use std::sync::LazyLock;

use super::params::Params;
use super::{Inputs, Outputs};
use crate::fmi2::declare::{Declarations, Variables};
use crate::fmi2::description::{self, Facts};
use crate::fmi2::{
    Causality, EnumVariable, Experiment, Guid, StateVariable, Table, Variability, Variable,
    Variant, VariantDecl,
};

include!(concat!(env!("OUT_DIR"), "/facts.rs"));

pub const DEFAULT_TOLERANCE: f64 = DEFAULT_EXPERIMENT.tolerance;

/// Declares the continuous states in state-vector order: `INDEX = vr, name, unit, derivative
/// unit, nominal, description;` gives `state::INDEX`, the state variable (value reference vr)
/// and its derivative `der(name)` (vr + 1). The nominal is the model's own scale at the
/// default parameters (fmi2GetNominalsOfContinuousStates returns the scale of the parameters
/// in use; a test keeps the two close).
macro_rules! continuous_states {
    ($($index:ident = $vr:literal, $name:literal, $unit:literal, $der_unit:literal, $nominal:literal, $description:literal;)*) => {
        /// Indices into the state vector.
        pub mod state {
            #[allow(non_camel_case_types, clippy::upper_case_acronyms)]
            enum Index { $($index,)* }
            $(pub const $index: usize = Index::$index as usize;)*
        }
        pub const STATES: &[StateVariable] = &[$(StateVariable {
            vr: $vr,
            der_vr: $vr + 1,
            name: $name,
            der_name: concat!("der(", $name, ")"),
            der_description: concat!("time derivative of ", $name),
            unit: $unit,
            der_unit: $der_unit,
            nominal: $nominal,
            description: $description,
        },)*];
    };
}

/// Declares the event indicators in fmi2GetEventIndicators order: `INDEX = name,
/// description;`. Each changes sign at a mode switch or at a kink of the right-hand side; one
/// that cannot cross in the configuration or mode in use holds -1.
macro_rules! event_indicators {
    ($($index:ident = $name:literal, $description:literal;)*) => {
        /// Indices into the event-indicator vector.
        pub mod indicator {
            #[allow(non_camel_case_types, clippy::upper_case_acronyms)]
            enum Index { $($index,)* }
            $(pub const $index: usize = Index::$index as usize;)*
        }
        pub const EVENT_INDICATORS: &[(&str, &str)] = &[$(($name, $description),)*];
    };
}

continuous_states! {
    SPOOL_X = 75, "spool.x", "m", "m/s", 1e-3, "spool position (= the output x_v)";
    SPOOL_V = 77, "spool.v", "m/s", "m/s2", 0.5, "spool velocity";
    CHAMBER_A_S = 79, "chamber_A.s", "1", "1/s", 0.021, "log specific volume ln(theta(p_A)) of the oil-air mixture in chamber A (a state better conditioned than p_A near the cavitation floor)";
    CHAMBER_B_S = 81, "chamber_B.s", "1", "1/s", 0.021, "log specific volume ln(theta(p_B)) of the oil-air mixture in chamber B";
    PISTON_Y = 83, "piston.y", "m", "m/s", 0.3, "piston position (= the output y; held at the imposed motion in motion_input causality)";
    PISTON_V = 85, "piston.v", "m/s", "m/s2", 0.516, "piston velocity (= the output v)";
    SUPPLY_S = 87, "supply.s", "1", "1/s", 0.021, "log specific volume of the supply volume (pump supply models; constant with ideal_source)";
    RELIEF_X = 89, "relief.x", "Pa", "Pa/s", 2.1e7, "relief-valve opening: the overpressure the poppet has followed (pump supply models)";
    PUMP_STROKE = 91, "pump.stroke", "1", "1/s", 1.0, "stroke fraction of the compensated pump (compensated_pump only)";
    CONTROL_E_INT = 93, "control.e_int", "m.s", "m", 0.3, "integral of the position error (closed-loop control modes)";
    CONTROL_Y_D = 95, "control.y_d", "m", "m/s", 0.3, "filtered position demand (pid_feedforward)";
    CONTROL_V_D = 97, "control.v_d", "m/s", "m/s2", 0.516, "rate of the filtered position demand (pid_feedforward)";
    SOLENOID_I_1 = 99, "solenoid.i_1", "A", "A/s", 0.5, "current of coil 1, pulling +x (solenoid)";
    SOLENOID_I_2 = 101, "solenoid.i_2", "A", "A/s", 0.5, "current of coil 2, pulling -x (solenoid)";
    EHSV_THETA = 103, "ehsv.theta", "rad", "rad/s", 0.004, "armature-flapper angle (ehsv)";
    EHSV_OMEGA = 105, "ehsv.omega", "rad/s", "rad/s2", 8.944, "armature-flapper angular velocity (ehsv)";
    EHSV_P_A = 107, "ehsv.p_a", "Pa", "Pa/s", 1e5, "pressure of pilot chamber a, driving both spools to +x (ehsv)";
    EHSV_P_B = 109, "ehsv.p_b", "Pa", "Pa/s", 1e5, "pressure of pilot chamber b (ehsv)";
    EHSV_X_B = 111, "ehsv.x_B", "m", "m/s", 5e-4, "position of spool B, metering B->T for x > 0 (ehsv; spool A is spool.x)";
    EHSV_V_B = 113, "ehsv.v_B", "m/s", "m/s2", 2.236, "velocity of spool B (ehsv)";
    PILOT_LAMBDA_A = 115, "pilot.lambda_a", "Wb", "V", 0.1, "flux linkage of solenoid a, pushing the pilot to +x (pilot_operated)";
    PILOT_I_DA = 117, "pilot.i_da", "A", "A/s", 0.1, "eddy current of solenoid a (pilot_operated)";
    PILOT_LAMBDA_B = 119, "pilot.lambda_b", "Wb", "V", 0.1, "flux linkage of solenoid b (pilot_operated)";
    PILOT_I_DB = 121, "pilot.i_db", "A", "A/s", 0.1, "eddy current of solenoid b (pilot_operated)";
    PILOT_X_P = 123, "pilot.x_p", "m", "m/s", 2e-3, "pilot spool position (pilot_operated; the main spool is spool.x)";
    PILOT_V_P = 125, "pilot.v_p", "m/s", "m/s2", 0.1, "pilot spool velocity (pilot_operated)";
    PILOT_P_A = 127, "pilot.p_a", "Pa", "Pa/s", 1e5, "pressure of control chamber a, pushing the main spool to +x (pilot_operated)";
    PILOT_P_B = 129, "pilot.p_b", "Pa", "Pa/s", 1e5, "pressure of control chamber b (pilot_operated)";
    PILOT_E_X = 131, "pilot.e_x", "m.s", "m", 1e-4, "integral of the main-spool position error of the valve's PID (pilot_operated)";
    PILOT_E_IA = 133, "pilot.e_ia", "A.s", "A", 1e-3, "integral of the current error of solenoid a's PI (pilot_operated)";
    PILOT_E_IB = 135, "pilot.e_ib", "A.s", "A", 1e-3, "integral of the current error of solenoid b's PI (pilot_operated)";
}

event_indicators! {
    SPOOL_UPPER = "spool.upper", "free spool: (x_v - x_max)/x_max reaches the upper stop; held at it: (x_max - x_ref)/x_max, the command pulls it away";
    SPOOL_LOWER = "spool.lower", "free spool: (-x_max - x_v)/x_max reaches the lower stop; held at it: (x_ref + x_max)/x_max";
    PISTON_RETRACTED = "piston.retracted", "sliding: -y/stroke reaches the retracted stop; at it: (F_app - F_s)/F_scale breaks it away";
    PISTON_EXTENDED = "piston.extended", "sliding: (y - stroke)/stroke reaches the extended stop; at it: (-F_app - F_s)/F_scale breaks it away";
    PISTON_STICK = "piston.stick", "sliding with friction: the velocity -v/v_scale (extending) or v/v_scale (retracting) reaches zero; stuck: (|F_app| - F_s)/F_scale breaks it away";
    VALVE_EDGE_PA = "valve.edge_PA", "opening of edge P->A, (x_v - overlap_PA)/x_max: the flow area's branch changes at 0";
    VALVE_EDGE_AT = "valve.edge_AT", "opening of edge A->T, (-x_v - overlap_AT)/x_max";
    VALVE_EDGE_PB = "valve.edge_PB", "opening of edge P->B, (-x_v - overlap_PB)/x_max";
    VALVE_EDGE_BT = "valve.edge_BT", "opening of edge B->T, (x_v - overlap_BT)/x_max";
    CONTROL_SATURATION = "control.saturation", "closed loop: the controller output leaves its limit, |raw| - limit (in units of the limit)";
    CONTROL_ERROR = "control.error", "closed loop with integral action: the position error e/stroke, whose sign switches the anti-windup on and off while saturated";
    CONTROL_V_D = "control.v_d", "pid_feedforward: v_d/v_scale, the feedforward switches between seed 000 eq. 2.21a and 2.21b";
    RELIEF_CRACK = "relief.crack", "pump supply: (p_supply - p_crack)/p_scale, the relief valve starts or stops opening";
    RELIEF_DROP = "relief.drop", "pump supply: (x_rel - (p_supply - p_T))/p_scale, the relief flow changes from k x_rel to its limit k (p_supply - p_T)";
    PUMP_CUT_IN = "pump.cut_in", "compensated_pump: (p_supply - p_cut_in)/p_scale, the compensator's stroke demand leaves 1";
    PUMP_CUT_OFF = "pump.cut_off", "compensated_pump: (p_supply - p_cut_off)/p_scale, the compensator's stroke demand reaches 0";
    VALVE_G1 = "valve.g1", "valve models other than ideal_servo: the valve's 1st event function in its mode (spool stops by position or by the force at rest, PWM edges in s, drive current zero); -1 when unused";
    VALVE_G2 = "valve.g2", "the valve's 2nd event function (see valve.g1)";
    VALVE_G3 = "valve.g3", "the valve's 3rd event function (see valve.g1)";
    VALVE_G4 = "valve.g4", "the valve's 4th event function (see valve.g1)";
    VALVE_G5 = "valve.g5", "the valve's 5th event function (see valve.g1)";
    VALVE_G6 = "valve.g6", "the valve's 6th event function (see valve.g1)";
    VALVE_G7 = "valve.g7", "the valve's 7th event function (see valve.g1)";
    VALVE_G8 = "valve.g8", "the valve's 8th event function (see valve.g1)";
}

pub const N_STATES: usize = STATES.len();
pub const N_EVENT_INDICATORS: usize = EVENT_INDICATORS.len();

/// The local variables of the states and their derivatives.
fn state_locals() -> impl Iterator<Item = Variable> {
    STATES.iter().flat_map(|s| {
        let local = |vr, name, unit, description| Variable {
            vr,
            name,
            causality: Causality::Local,
            variability: Variability::Continuous,
            unit,
            display_unit: "",
            start: 0.0,
            min: f64::NEG_INFINITY,
            min_exclusive: false,
            max: f64::INFINITY,
            description,
        };
        [
            local(s.vr, s.name, s.unit, s.description),
            local(s.der_vr, s.der_name, s.der_unit, s.der_description),
        ]
    })
}

/// Every declaration of the model, checked: value references dense from 0, names unique,
/// starts within their ranges.
fn tables() -> (Vec<Variable>, Vec<EnumVariable>) {
    let mut d = Declarations::of::<Inputs>();
    <Outputs as Variables>::declare(&mut d);
    <Params as Variables>::declare(&mut d);
    d.reals.extend(state_locals());
    d.into_tables()
        .unwrap_or_else(|e| panic!("the model's declarations: {e}"))
}

/// How many Real variables are declared (states and their derivatives included).
pub const N_REALS: usize = <Inputs as Variables>::REALS
    + <Outputs as Variables>::REALS
    + <Params as Variables>::REALS
    + 2 * STATES.len();
/// How many enumeration parameters are declared.
pub const N_ENUMS: usize = <Params as Variables>::ENUMS;

/// Real variables, indexed by value reference (states and their derivatives included).
pub static VARIABLES: Table<Variable, N_REALS> = Table::new(|| {
    let (reals, _) = tables();
    std::array::from_fn(|k| reals[k])
});
/// Enumeration parameters, indexed by (Integer) value reference.
pub static ENUM_VARIABLES: Table<EnumVariable, N_ENUMS> = Table::new(|| {
    let (_, enums) = tables();
    std::array::from_fn(|k| enums[k])
});

/// The value reference of the Real variable `name`.
pub fn real_vr(name: &str) -> Option<u32> {
    VARIABLES.iter().find(|v| v.name == name).map(|v| v.vr)
}

/// The value reference of the enumeration `name`.
pub fn enum_vr(name: &str) -> Option<u32> {
    ENUM_VARIABLES.iter().find(|v| v.name == name).map(|v| v.vr)
}

/// Whether the variant `v` lists the variable `name` (`None`: the full FMU lists all).
pub fn listed(v: Option<&VariantDecl>, name: &str) -> bool {
    match v {
        None => true,
        Some(v) => name != v.preset_variable && !v.hidden.iter().any(|p| name.starts_with(p)),
    }
}

/// Everything the model description of the full FMU (`None`) or a variant declares, as
/// facts for [`description::model_description`], with `token` as its GUID.
pub fn facts<'a>(variant: Option<&'a VariantDecl>, token: &'a str) -> Facts<'a> {
    let (model_name, description, experiment) = match variant {
        None => (MODEL_NAME, DESCRIPTION, DEFAULT_EXPERIMENT),
        Some(v) => (v.model_name, v.description, v.experiment),
    };
    Facts {
        model_name,
        model_identifier: MODEL_IDENTIFIER,
        description,
        version: env!("CARGO_PKG_VERSION"),
        generation_tool: concat!("servo-cylinder-fmu ", env!("CARGO_PKG_VERSION")),
        token,
        experiment,
        display_units: DISPLAY_UNITS,
        variables: &VARIABLES,
        enums: &ENUM_VARIABLES,
        states: STATES,
        event_indicators: N_EVENT_INDICATORS,
    }
}

/// The GUID of the full FMU or a variant: a hash of what its model description declares.
fn token_of(variant: Option<&VariantDecl>) -> Guid {
    let f = facts(variant, "");
    let listed_reals: Vec<&Variable> = f
        .variables
        .iter()
        .filter(|v| listed(variant, v.name))
        .collect();
    let listed_enums: Vec<&EnumVariable> =
        f.enums.iter().filter(|e| listed(variant, e.name)).collect();
    description::token(&format!(
        "{} {} {} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
        f.model_name,
        f.description,
        f.version,
        f.experiment,
        f.display_units,
        listed_reals,
        listed_enums,
        STATES,
        EVENT_INDICATORS,
        crate::fmi2::LOG_CATEGORIES,
    ))
}

/// The full FMU's GUID.
pub static INSTANTIATION_TOKEN: LazyLock<Guid> = LazyLock::new(|| token_of(None));

/// The variant FMUs with their GUIDs and the enumeration values their GUIDs preset.
pub static VARIANTS: Table<Variant, { VARIANT_DECLS.len() }> =
    Table::new(|| std::array::from_fn(|k| variant(&VARIANT_DECLS[k])));

fn variant(d: &'static VariantDecl) -> Variant {
    let e = ENUM_VARIABLES
        .iter()
        .find(|e| e.name == d.preset_variable)
        .unwrap_or_else(|| {
            panic!(
                "variant {}: no enumeration {}",
                d.model_name, d.preset_variable
            )
        });
    let item = e
        .items
        .iter()
        .position(|i| *i == d.preset_item)
        .unwrap_or_else(|| {
            panic!(
                "variant {}: {} has no item {}",
                d.model_name, e.name, d.preset_item
            )
        });
    Variant {
        decl: *d,
        token: token_of(Some(d)),
        enums: [(e.vr, item as i32 + 1)],
    }
}

/// The full FMU's (`None`) or a variant's model description.
pub fn model_description(
    variant: Option<&VariantDecl>,
) -> Result<fmi_schema::fmi2::Fmi2ModelDescription, String> {
    let token = match variant {
        None => *INSTANTIATION_TOKEN,
        Some(d) => token_of(Some(d)),
    };
    let f = facts(variant, &token);
    description::model_description(&f, &|name| listed(variant, name))
}
