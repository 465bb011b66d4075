//! The valve family inside the servo model: which member drives the cylinder, where
//! its states sit in the model's state vector, and its discrete state in the FMU state blob.
//!
//! Every member is a [`ValveModel`](crate::components::valves::ValveModel) with `M` states of its own. They live in a fixed superset
//! of the model's state vector: the main spool's position and velocity are always
//! `spool.x`/`spool.v` (so the output `x_v` means the same for every member), the rest of a
//! member's states have their own slots (`solenoid.*`, `ehsv.*`, `pilot.*`). A member's index
//! table maps its state k to its slot; the slots of the other members are inactive (derivative
//! exactly 0, skipped by the integrator's Jacobian and error norm).

use super::params::{Params, ValveKind};
use super::variables::state;
use super::{N_STATES, V_V, X_V};
use crate::components::spool_dynamics::SpoolMode;
use crate::components::valves::ehsv::Ehsv;
use crate::components::valves::pilot_operated::valve::PilotOperatedValve;
use crate::components::valves::pilot_operated::{DrivePhase, PwmSolenoid};
use crate::components::valves::proportional::ProportionalValve;
use crate::components::valves::solenoid_valve::SolenoidValve;
use crate::fmi2::state_blob::{Reader, Writer};

/// The member in use, with its discrete state (stop modes, PWM phases). The ideal servovalve's
/// spool mode stays in [`super::Dynamics::spool_mode`], as before the family existed.
// One per instance, copied only where the model copies its Dynamics (model exchange's event
// look-ahead): inline keeps that copy allocation-free, which a Box would not.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
pub enum Valve {
    IdealServo,
    Proportional(ProportionalValve),
    Solenoid(SolenoidValve),
    Ehsv(Ehsv),
    PilotOperated(PilotOperatedValve),
}

/// Slots of the proportional valve's states x_v, v_v.
pub const PROPORTIONAL_STATES: [usize; 2] = [X_V, V_V];
/// Slots of the solenoid valve's states i1, i2, x, v.
pub const SOLENOID_STATES: [usize; 4] = [state::SOLENOID_I_1, state::SOLENOID_I_2, X_V, V_V];
/// Slots of the EHSV's states θ, θ̇, P_a, P_b, x_a, ẋ_a (spool A is the main spool), x_b, ẋ_b.
pub const EHSV_STATES: [usize; 8] = [
    state::EHSV_THETA,
    state::EHSV_OMEGA,
    state::EHSV_P_A,
    state::EHSV_P_B,
    X_V,
    V_V,
    state::EHSV_X_B,
    state::EHSV_V_B,
];
/// Slots of the pilot-operated valve's states λ_a, i_da, λ_b, i_db, x_p, v_p, P_a, P_b, x_m,
/// v_m (the main spool), ∫e_x, ∫e_ia, ∫e_ib.
pub const PILOT_STATES: [usize; 13] = [
    state::PILOT_LAMBDA_A,
    state::PILOT_I_DA,
    state::PILOT_LAMBDA_B,
    state::PILOT_I_DB,
    state::PILOT_X_P,
    state::PILOT_V_P,
    state::PILOT_P_A,
    state::PILOT_P_B,
    X_V,
    V_V,
    state::PILOT_E_X,
    state::PILOT_E_IA,
    state::PILOT_E_IB,
];

/// A member's own states out of the model's state vector.
pub fn gather<T: Copy, const M: usize>(x: &[T; N_STATES], slots: &[usize; M]) -> [T; M] {
    std::array::from_fn(|k| x[slots[k]])
}

/// A member's own states (or their derivatives) into the model's state vector.
pub fn scatter<T: Copy, const M: usize>(x: &mut [T; N_STATES], slots: &[usize; M], v: &[T; M]) {
    for (&slot, &value) in slots.iter().zip(v) {
        x[slot] = value;
    }
}

/// Runs `$body` with `$v` bound to the member in use and `$slots` to its index table, or
/// `$ideal` for the ideal servovalve (one arm per member: the bodies are generic over M).
macro_rules! with_member {
    ($valve:expr, $v:ident, $slots:ident => $body:expr, ideal => $ideal:expr) => {
        match $valve {
            $crate::model::valve::Valve::IdealServo => $ideal,
            $crate::model::valve::Valve::Proportional($v) => {
                let $slots = &$crate::model::valve::PROPORTIONAL_STATES;
                $body
            }
            $crate::model::valve::Valve::Solenoid($v) => {
                let $slots = &$crate::model::valve::SOLENOID_STATES;
                $body
            }
            $crate::model::valve::Valve::Ehsv($v) => {
                let $slots = &$crate::model::valve::EHSV_STATES;
                $body
            }
            $crate::model::valve::Valve::PilotOperated($v) => {
                let $slots = &$crate::model::valve::PILOT_STATES;
                $body
            }
        }
    };
}
pub(crate) use with_member;

impl Valve {
    /// The member `p.valve_kind` names, at rest in its modes.
    pub fn from_params(p: &Params) -> Self {
        match p.valve_kind {
            ValveKind::IdealServo => Valve::IdealServo,
            ValveKind::Proportional => Valve::Proportional(p.proportional),
            ValveKind::Solenoid => Valve::Solenoid(p.solenoid),
            ValveKind::Ehsv => Valve::Ehsv(p.ehsv),
            ValveKind::PilotOperated => Valve::PilotOperated(p.pilot),
        }
    }

    /// The slots this member moves (the main spool's included).
    pub fn slots(&self) -> &'static [usize] {
        with_member!(self, _v, slots => slots, ideal => &[X_V, V_V])
    }

    /// Writes the discrete state: the stop modes, and for the PWM drives their phase, period
    /// start and sampled duty, so that a restored run continues bit-identically.
    pub fn save(&self, w: &mut Writer) {
        match self {
            Valve::IdealServo => {}
            Valve::Proportional(v) => w.u8(v.mode as u8),
            Valve::Solenoid(v) => w.u8(v.mode as u8),
            Valve::Ehsv(v) => {
                w.u8(v.mode.0 as u8);
                w.u8(v.mode.1 as u8);
            }
            Valve::PilotOperated(v) => {
                w.u8(v.mode.0 as u8);
                w.u8(v.mode.1 as u8);
                for d in [&v.drive_a, &v.drive_b] {
                    w.u8(d.phase as u8);
                    w.f64(d.t_period);
                    w.f64(d.d_c);
                }
            }
        }
    }

    /// Reads what [`Self::save`] wrote into this member (the same `valve.model`: the blob's
    /// parameters rebuilt it).
    pub fn restore(&mut self, r: &mut Reader) -> Result<(), String> {
        let mode = |r: &mut Reader| -> Result<SpoolMode, String> {
            SpoolMode::from_u8(r.u8()?)
                .ok_or_else(|| "state blob holds an unknown valve mode".into())
        };
        match self {
            Valve::IdealServo => {}
            Valve::Proportional(v) => v.mode = mode(r)?,
            Valve::Solenoid(v) => v.mode = mode(r)?,
            Valve::Ehsv(v) => v.mode = (mode(r)?, mode(r)?),
            Valve::PilotOperated(v) => {
                v.mode = (mode(r)?, mode(r)?);
                for d in [&mut v.drive_a, &mut v.drive_b] {
                    restore_drive(d, r)?;
                }
            }
        }
        Ok(())
    }
}

fn restore_drive(d: &mut PwmSolenoid, r: &mut Reader) -> Result<(), String> {
    d.phase = match r.u8()? {
        0 => DrivePhase::On,
        1 => DrivePhase::Off,
        2 => DrivePhase::Blocked,
        _ => return Err("state blob holds an unknown PWM drive phase".into()),
    };
    d.t_period = r.finite("PWM period start")?;
    d.d_c = r.finite("PWM duty")?;
    if !(0.0..=1.0).contains(&d.d_c) {
        return Err("state blob holds a PWM duty outside 0 ... 1".into());
    }
    Ok(())
}
