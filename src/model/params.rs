//! The model's parameters: each declared on the field that holds it (here or in the component
//! it belongs to), set by value reference, then checked against each other (each value is
//! already within its own min/max when it gets here).

use fmu_derive::{Enumeration, Variables};

use crate::components::chamber::Fluid;
use crate::components::controller::{Feedforward, Pid, ReferenceFilter};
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
use crate::fmi2::declare::Variables as _;

/// Highest PWM frequency \[Hz\] of the switching drive: its events bound the cost of a step.
pub const MAX_SWITCHING_PWM_HZ: f64 = 5000.0;

/// What feeds port P.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Enumeration)]
#[enumeration(name = "SupplyModel")]
pub enum Supply {
    /// p_S and p_T are inputs (an ideal pressure source)
    #[default]
    IdealSource,
    /// fixed-displacement pump with volumetric leakage into the supply volume, relief valve to
    /// tank
    FixedPump,
    /// pressure-compensated variable-displacement pump into the supply volume, relief valve to
    /// tank
    CompensatedPump,
}

/// Where the valve command comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Enumeration)]
#[enumeration(name = "ControlMode")]
pub enum Control {
    /// the valve command u is an input
    #[default]
    OpenLoop,
    /// seed 000 feedforward (eq. 2.21) plus PID (eq. 2.15) on the position demand y_ref, output u
    PidFeedforward,
    /// PI on the position error whose output is a spool-position demand (Hopsan-style), clipped
    /// to the spool stroke
    PiSpool,
}

/// Which member of the valve family drives the cylinder.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Enumeration)]
#[enumeration(name = "ValveModel")]
pub enum ValveKind {
    /// servovalve with a second-order position-controlled spool and four metering edges
    /// (geometric or datasheet parameters)
    #[default]
    IdealServo,
    /// the same spool behind a deadband (all four edges overlapped by
    /// valve.proportional.deadband) with an optional deadband jump
    Proportional,
    /// direct-operated single-stage valve of seed 000 (two coils with their RL circuits, solenoid
    /// forces, centring springs, flow forces, spool stops), u scales the coil voltages
    Solenoid,
    /// two-stage two-spool flapper-nozzle servovalve of seed 001 (torque motor, compressible
    /// pilot chambers, two boost spools), u scales the torque-motor current
    Ehsv,
    /// pilot-operated proportional valve of seed 002 (two PWM-driven solenoids, U-notch pilot
    /// spool, control chambers, main spool, position PID and current PIs), u is the main-spool
    /// position demand
    PilotOperated,
}

/// How the ideal servovalve's edges and spool are given.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Enumeration)]
#[enumeration(name = "ValveParameterisation")]
pub enum ValveParameterisation {
    /// valve.w_A, valve.w_B, valve.c_r, valve.omega, valve.zeta as given
    #[default]
    Geometric,
    /// w_A, c_r, omega and zeta from valve.Q_nom, valve.dp_nom, valve.Q_leak, valve.p_leak,
    /// valve.f_90, valve.f_3dB (w_B/w_A = cylinder.A_B/cylinder.A_A), for ideal_servo and
    /// proportional
    Datasheet,
}

/// How the load model couples to the rod.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Enumeration)]
#[enumeration(name = "LoadCausality")]
pub enum LoadCausality {
    /// the FMU owns the moving mass load.m and takes the external force F_ext
    #[default]
    ForceInput,
    /// the external model owns the mass and imposes the rod motion y_in, v_in, and the FMU
    /// returns the rod force F_rod
    MotionInput,
}

#[derive(Clone, Copy, Debug, Default, Variables)]
#[variable(vr = 24, name = "cylinder.A_A", unit = "m2", start = 3.117e-3, min = 0.0, exclusive_min, max = 10.0, targets(a_a, feedforward.a_a),
    description = "piston area on the cap side (chamber A)")]
#[variable(vr = 25, name = "cylinder.A_B", unit = "m2", start = 2.099e-3, min = 0.0, exclusive_min, max = 10.0, targets(a_b, feedforward.a_b),
    description = "annulus area on the rod side (chamber B)")]
pub struct Params {
    #[variable(
        vr = 3,
        name = "valve.model",
        enumeration,
        description = "which valve model drives the cylinder (its parameters: valve.* for ideal_servo and proportional, valve.solenoid.*, valve.ehsv.*, valve.pilot.*)"
    )]
    pub valve_kind: ValveKind,
    #[variable(
        vr = 4,
        name = "valve.parameterisation",
        enumeration,
        description = "how the ideal servovalve's stage and spool (also the proportional valve's) are specified"
    )]
    pub parameterisation: ValveParameterisation,
    /// The members of the valve family as the parameters give them (each with its modes at
    /// rest); the one of `valve_kind` moves, the others only lend their state scales.
    #[nested]
    pub proportional: ProportionalValve,
    #[nested]
    pub solenoid: SolenoidValve,
    #[nested]
    pub ehsv: Ehsv,
    #[nested]
    pub pilot: PilotOperatedValve,
    #[variable(
        vr = 2,
        name = "load.causality",
        enumeration,
        description = "how the load model couples to the rod"
    )]
    pub load_causality: LoadCausality,
    #[variable(
        vr = 0,
        name = "supply.model",
        enumeration,
        description = "what feeds port P"
    )]
    pub supply: Supply,
    #[variable(
        vr = 1,
        name = "control.mode",
        enumeration,
        description = "where the valve command comes from"
    )]
    pub control: Control,
    #[nested]
    pub pump: Pump,
    #[nested]
    pub compensator: Compensator,
    #[nested]
    pub relief: ReliefValve,
    /// Supply volume \[m³\].
    #[variable(
        vr = 49,
        name = "supply.V",
        unit = "m3",
        start = 1e-3,
        min = 0.0,
        exclusive_min,
        max = 100.0,
        description = "volume between pump, relief valve and port P (pump supply models)"
    )]
    pub v_supply: f64,
    /// Load spring to ground [N/m], relaxed at y = 0.
    #[variable(
        vr = 71,
        name = "load.k",
        unit = "N/m",
        start = 0.0,
        min = 0.0,
        max = 1e12,
        description = "spring from the rod to ground, relaxed at y = 0 (seed 000's k_s y load); adds to F_ext"
    )]
    pub k_load: f64,
    /// Initial supply pressure \[Pa\].
    #[variable(
        vr = 50,
        name = "supply.p_start",
        unit = "Pa",
        start = 1e5,
        min = 1e-3,
        max = 1e9,
        description = "initial supply pressure (pump supply models)"
    )]
    pub p_supply_start: f64,
    #[nested]
    pub pid: Pid,
    #[nested]
    pub feedforward: Feedforward,
    /// Weight of the feedforward \[1\].
    #[variable(
        vr = 63,
        name = "control.ff_gain",
        unit = "1",
        start = 1.0,
        min = 0.0,
        max = 1.0,
        description = "pid_feedforward: weight of the feedforward (1 = eq. 2.21, 0 = feedback only)"
    )]
    pub ff_gain: f64,
    #[nested]
    pub filter: ReferenceFilter,
    /// PI on the spool demand: [m/m], [m/(m·s)].
    #[variable(
        vr = 68,
        name = "control.kp_spool",
        unit = "1",
        start = 0.02,
        description = "pi_spool: proportional gain, spool metres per metre of error"
    )]
    pub kp_spool: f64,
    #[variable(
        vr = 69,
        name = "control.ki_spool",
        unit = "1/s",
        start = 0.0,
        description = "pi_spool: integral gain, spool metres per metre-second of error"
    )]
    pub ki_spool: f64,
    /// The ideal servovalve's edges and spool (after the datasheet conversion if chosen).
    #[nested]
    pub valve: SpoolValve,
    #[nested]
    pub spool: SpoolDynamics,
    /// The datasheet figures of `valve.parameterisation = datasheet`.
    #[nested]
    pub datasheet: Datasheet,
    #[nested]
    pub piston: Piston,
    #[nested]
    pub fluid: Fluid,
    /// Piston areas \[m²\]: cap side A, rod side B.
    pub a_a: f64,
    pub a_b: f64,
    /// Chamber volumes at their smallest \[m³\].
    #[variable(
        vr = 27,
        name = "cylinder.V_A0",
        unit = "m3",
        start = 2e-4,
        min = 0.0,
        exclusive_min,
        max = 100.0,
        description = "volume of chamber A at y = 0, hoses included (its smallest)"
    )]
    pub v_a0: f64,
    #[variable(
        vr = 28,
        name = "cylinder.V_B0",
        unit = "m3",
        start = 2e-4,
        min = 0.0,
        exclusive_min,
        max = 100.0,
        description = "volume of chamber B at y = stroke, hoses included (its smallest)"
    )]
    pub v_b0: f64,
    /// Internal leakage coefficient [m³/(s·Pa)].
    #[variable(
        vr = 32,
        name = "cylinder.C_leak",
        unit = "m3/(s.Pa)",
        start = 2e-13,
        min = 0.0,
        max = 1e-6,
        description = "laminar internal leakage coefficient A -> B across the piston"
    )]
    pub c_leak: f64,
    #[variable(
        vr = 29,
        name = "cylinder.y_start",
        unit = "m",
        start = 0.1,
        min = 0.0,
        max = 100.0,
        description = "initial piston position (0 ... stroke)"
    )]
    pub y_start: f64,
    #[variable(
        vr = 30,
        name = "cylinder.p_A_start",
        unit = "Pa",
        start = 1e5,
        min = 1e-3,
        max = 1e9,
        description = "initial pressure in chamber A (absolute)"
    )]
    pub p_a_start: f64,
    #[variable(
        vr = 31,
        name = "cylinder.p_B_start",
        unit = "Pa",
        start = 1e5,
        min = 1e-3,
        max = 1e9,
        description = "initial pressure in chamber B (absolute)"
    )]
    pub p_b_start: f64,
}

impl Params {
    /// The parameters from the variables' values (Reals and enumerations by value reference),
    /// completed and checked.
    pub fn from_values(reals: &[f64], enums: &[i32]) -> Result<Self, String> {
        let mut p = Params::default();
        for (vr, &v) in reals.iter().enumerate() {
            p.set_real(vr as u32, v);
        }
        for (vr, &v) in enums.iter().enumerate() {
            p.set_integer(vr as u32, v);
        }
        p.complete()?;
        p.check()?;
        Ok(p)
    }

    /// The external model imposes the rod motion (y_in, v_in) instead of a force.
    pub fn motion_input(&self) -> bool {
        self.load_causality == LoadCausality::MotionInput
    }

    /// What follows from the declared values: the fluid in every metering edge, the datasheet
    /// conversion, the proportional valve built on the ideal one, the feedforward's gains.
    fn complete(&mut self) -> Result<(), String> {
        let fluid = self.fluid;
        for o in [
            &mut self.valve.orifice,
            &mut self.solenoid.stage.orifice,
            &mut self.ehsv.pilot.orifice,
            &mut self.ehsv.stage.orifice,
            &mut self.pilot.pilot.orifice,
            &mut self.pilot.main.stage.orifice,
        ] {
            (o.rho, o.nu) = (fluid.rho, fluid.nu);
        }
        self.ehsv.pilot.beta = fluid.beta;
        if self.parameterisation == ValveParameterisation::Datasheet {
            self.apply_datasheet()?;
        }
        let u_eps = self.proportional.u_eps;
        self.proportional = ProportionalValve::new(
            self.valve,
            self.spool,
            self.proportional.deadband,
            (u_eps > 0.0).then_some(u_eps),
        );
        // Seed 000 valve gains: Q = C_v u sqrt(Δp) with C_v = C_d w x_max sqrt(2/ρ).
        let (cd, x_max) = (self.valve.orifice.cd, self.spool.x_max);
        let cv = |w: f64| cd * w * x_max * (2.0 / fluid.rho).sqrt();
        (self.feedforward.cv_a, self.feedforward.cv_b) = (cv(self.valve.w_a), cv(self.valve.w_b));
        Ok(())
    }

    /// w_A, w_B, c_r and the spool's dynamics from the datasheet figures; the datasheet
    /// describes a critical-centre valve, so its laps stay the geometric ones.
    fn apply_datasheet(&mut self) -> Result<(), String> {
        let sheet = Datasheet {
            // Not used: the command u is already normalised.
            i_rated: 1.0,
            ..self.datasheet
        };
        let design = Design {
            x_max: self.spool.x_max,
            width_ratio: self.a_b / self.a_a,
            orifice: self.valve.orifice,
        };
        let (v, s) = sheet
            .to_geometry(&design)
            .map_err(|m| format!("valve.parameterisation = datasheet: {m}"))?;
        (self.valve.w_a, self.valve.w_b, self.valve.c_r) = (v.w_a, v.w_b, v.c_r);
        self.spool = s;
        Ok(())
    }

    /// The constraints between variables, each refused with the names and the limit.
    fn check(&self) -> Result<(), String> {
        let f_pwm = self.pilot.drive_a.pwm.f_p;
        if self.valve_kind == ValveKind::PilotOperated
            && !self.pilot.drive_a.averaged()
            && f_pwm > MAX_SWITCHING_PWM_HZ
        {
            return Err(format!(
                "valve.pilot.f_pwm = {f_pwm} Hz with valve.pilot.drive = switching: at most \
                 {MAX_SWITCHING_PWM_HZ} Hz (every period is two located events); above that \
                 the current ripple is small and valve.pilot.drive = averaged is the model"
            ));
        }
        let x_max = self.spool.x_max;
        for (name, lap) in [
            ("valve.overlap_PA", self.valve.overlap_pa),
            ("valve.overlap_AT", self.valve.overlap_at),
            ("valve.overlap_PB", self.valve.overlap_pb),
            ("valve.overlap_BT", self.valve.overlap_bt),
        ] {
            if lap.abs() >= x_max {
                return Err(format!(
                    "{name} = {lap} m must be smaller in magnitude than valve.x_max = {x_max} m (an overlap that large never opens, an underlap that large never closes)"
                ));
            }
        }
        if self.solenoid.x_max >= self.solenoid.solenoid.g0 {
            return Err(format!(
                "valve.solenoid.x_max = {} m must lie below valve.solenoid.g0 = {} m (the armature would close its air gap)",
                self.solenoid.x_max, self.solenoid.solenoid.g0
            ));
        }
        if self.ehsv.motor.k_m >= self.ehsv.motor.k_a {
            return Err(format!(
                "valve.ehsv.K_m = {} N.m/rad must stay below valve.ehsv.K_a = {} N.m/rad (else the armature has no stable null)",
                self.ehsv.motor.k_m, self.ehsv.motor.k_a
            ));
        }
        if self.pilot.main.stage.overlap_pa >= self.pilot.main.x_max {
            return Err(format!(
                "valve.pilot.overlap = {} m must be smaller than valve.pilot.x_max = {} m (the main stage would never open)",
                self.pilot.main.stage.overlap_pa, self.pilot.main.x_max
            ));
        }
        let stroke = self.piston.stroke;
        if self.y_start > stroke {
            return Err(format!(
                "cylinder.y_start = {} m lies beyond cylinder.stroke = {stroke} m",
                self.y_start
            ));
        }
        let f = self.piston.friction;
        if f.f_c > f.f_s {
            return Err(format!(
                "friction.F_c = {} N exceeds friction.F_s = {} N; the Tustin law needs Coulomb friction at most the breakaway level",
                f.f_c, f.f_s
            ));
        }
        if self.supply == Supply::CompensatedPump
            && self.compensator.p_cut_off <= self.compensator.p_cut_in
        {
            return Err(format!(
                "pump.p_cut_off = {} Pa must lie above pump.p_cut_in = {} Pa",
                self.compensator.p_cut_off, self.compensator.p_cut_in
            ));
        }
        Ok(())
    }
}
