//! Model exchange (FMI 2.0 chapter 3) on an [`Instance`]: the master owns time and the
//! continuous states and integrates them; the instance evaluates derivatives, event indicators
//! and outputs at the (t, x) it is given. The model's modes change only in Event Mode
//! (fmi2NewDiscreteStates), so between events the right-hand side the integrator sees is a
//! smooth function, and every switch or kink is announced by a sign change of an indicator.

use super::{allowed, Instance, Phase};
use crate::fmi2::{Causality, Interface, Model, Status};

/// fmi2EventInfo, as fmi2NewDiscreteStates fills it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EventInfo {
    pub new_discrete_states_needed: bool,
    pub terminate_simulation: bool,
    pub nominals_of_continuous_states_changed: bool,
    pub values_of_continuous_states_changed: bool,
    pub next_event_time_defined: bool,
    /// \[s\]; meaningful only when `next_event_time_defined`.
    pub next_event_time: f64,
}

/// What a directional-derivative seed may be: a state (by position) or an input (by VR).
#[derive(Clone, Copy)]
enum Known {
    State(usize),
    Input(usize),
}

impl<M: Model> Instance<M> {
    fn check_me(&self, function: &str, mask: u8) -> Result<(), Status> {
        self.check_interface(function, Interface::ModelExchange, mask)
    }

    /// The array length the master passed (nx, ni) against the model's.
    fn check_len(
        &self,
        function: &str,
        what: &str,
        given: usize,
        wanted: usize,
    ) -> Result<(), Status> {
        if given == wanted {
            return Ok(());
        }
        Err(self.error(&format!(
            "{function}: {what} = {given} does not match this model's {wanted}"
        )))
    }

    /// Runs `f` on the model with its inputs up to date. In initialization mode on a model
    /// built for the purpose from the current start values (the instance's own is built at
    /// fmi2ExitInitializationMode).
    fn evaluate<R>(&mut self, function: &str, f: impl FnOnce(&mut M) -> R) -> Result<R, Status> {
        if self.phase == Phase::InitializationMode {
            return match self.build_model() {
                Ok(mut m) => Ok(f(&mut m)),
                Err(e) => Err(self.error(&format!("{function}: {e}"))),
            };
        }
        if self.model.is_none() {
            return Err(self.error(&format!("{function}: no model (internal error)")));
        }
        let (reals, rates) = (&self.reals, &self.input_rates);
        let model = self.model.as_mut().expect("checked above");
        model.set_inputs(reals, rates);
        Ok(f(model))
    }

    /// Refuses a non-finite result, naming it: nothing non-finite comes back with fmi2OK.
    fn finite(&self, function: &str, values: &[f64], name: impl Fn(usize) -> String) -> Status {
        match values.iter().position(|v| !v.is_finite()) {
            Some(i) => self.error(&format!(
                "{function}: {} = {} is not finite at t = {} s",
                name(i),
                values[i],
                self.time
            )),
            None => Status::Ok,
        }
    }

    pub fn set_time(&mut self, t: f64) -> Status {
        if let Err(s) = self.check_me("fmi2SetTime", allowed::SET_TIME) {
            return s;
        }
        if !(t.is_finite() && t >= self.start_time) {
            return self.error(&format!(
                "fmi2SetTime: time = {t} s must be finite and not before startTime = {} s",
                self.start_time
            ));
        }
        let Some(model) = self.model.as_mut() else {
            return self.error("fmi2SetTime: no model (internal error)");
        };
        model.set_time(t);
        self.time = t;
        self.outputs_stale = true;
        Status::Ok
    }

    /// All states are checked before any is taken: a refused call changes nothing.
    pub fn set_continuous_states(&mut self, x: &[f64]) -> Status {
        let f = "fmi2SetContinuousStates";
        if let Err(s) = self.check_me(f, allowed::SET_STATES) {
            return s;
        }
        if let Err(s) = self.check_len(f, "nx", x.len(), M::STATES.len()) {
            return s;
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return self.error(&format!(
                "{f}: refused {} = {} (x[{i}]) is not finite; nothing was set",
                M::STATES[i].name,
                x[i]
            ));
        }
        let Some(model) = self.model.as_mut() else {
            return self.error(&format!("{f}: no model (internal error)"));
        };
        model.set_continuous_states(x);
        self.outputs_stale = true;
        Status::Ok
    }

    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> Status {
        let f = "fmi2GetContinuousStates";
        if let Err(s) = self.check_me(f, allowed::GET_STATES) {
            return s;
        }
        if let Err(s) = self.check_len(f, "nx", x.len(), M::STATES.len()) {
            return s;
        }
        if let Err(s) = self.evaluate(f, |m| m.continuous_states(x)) {
            return s;
        }
        self.finite(f, x, |i| M::STATES[i].name.to_string())
    }

    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> Status {
        let f = "fmi2GetDerivatives";
        if let Err(s) = self.check_me(f, allowed::GET_DERIVATIVES) {
            return s;
        }
        if let Err(s) = self.check_len(f, "nx", dx.len(), M::STATES.len()) {
            return s;
        }
        if let Err(s) = self.evaluate(f, |m| m.state_derivatives(dx)) {
            return s;
        }
        self.finite(f, dx, |i| format!("der({})", M::STATES[i].name))
    }

    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> Status {
        let f = "fmi2GetEventIndicators";
        if let Err(s) = self.check_me(f, allowed::GET_STATES) {
            return s;
        }
        if let Err(s) = self.check_len(f, "ni", z.len(), M::EVENT_INDICATORS.len()) {
            return s;
        }
        if let Err(s) = self.evaluate(f, |m| m.event_indicators(z)) {
            return s;
        }
        self.finite(f, z, |i| format!("indicator {}", M::EVENT_INDICATORS[i].0))
    }

    /// Before initialization the nominals of the model description; afterwards the model's
    /// scales for the parameters in use.
    pub fn get_nominals(&mut self, nominals: &mut [f64]) -> Status {
        let f = "fmi2GetNominalsOfContinuousStates";
        if let Err(s) = self.check_me(f, allowed::GET_NOMINALS) {
            return s;
        }
        if let Err(s) = self.check_len(f, "nx", nominals.len(), M::STATES.len()) {
            return s;
        }
        if self.phase == Phase::Instantiated {
            for (n, s) in nominals.iter_mut().zip(M::STATES) {
                *n = s.nominal;
            }
            return Status::Ok;
        }
        if let Err(s) = self.evaluate(f, |m| m.state_nominals(nominals)) {
            return s;
        }
        self.finite(f, nominals, |i| format!("nominal of {}", M::STATES[i].name))
    }

    pub fn enter_event_mode(&mut self) -> Status {
        if let Err(s) = self.check_me("fmi2EnterEventMode", allowed::ENTER_EVENT_MODE) {
            return s;
        }
        self.phase = Phase::EventMode;
        Status::Ok
    }

    /// The model's switching rules at the current (t, x); they settle in one call, so no
    /// further iteration is needed. The model has no time events.
    pub fn new_discrete_states(&mut self) -> Result<EventInfo, Status> {
        let f = "fmi2NewDiscreteStates";
        self.check_me(f, allowed::NEW_DISCRETE_STATES)?;
        let want_events = self.wants_events();
        let mut lines: Vec<String> = Vec::new();
        let mut sink = |te: f64, what: &str| lines.push(format!("t = {te:.9} s: {what}"));
        let changed = self.evaluate(f, |m| {
            m.update_discrete_states(if want_events { Some(&mut sink) } else { None })
        })?;
        for l in &lines {
            self.log(Status::Ok, "logEvents", l);
        }
        self.outputs_stale = true;
        Ok(EventInfo {
            values_of_continuous_states_changed: changed,
            ..EventInfo::default()
        })
    }

    pub fn enter_continuous_time_mode(&mut self) -> Status {
        let f = "fmi2EnterContinuousTimeMode";
        if let Err(s) = self.check_me(f, allowed::ENTER_CONTINUOUS_TIME) {
            return s;
        }
        self.phase = Phase::ContinuousTimeMode;
        Status::Ok
    }

    /// (enterEventMode, terminateSimulation): this model never asks for either here; its
    /// switches come as state events through the indicators.
    pub fn completed_integrator_step(&mut self) -> Result<(bool, bool), Status> {
        self.check_me("fmi2CompletedIntegratorStep", allowed::COMPLETED_STEP)?;
        Ok((false, false))
    }

    fn known(&self, vr: u32) -> Option<Known> {
        if let Some(k) = M::STATES.iter().position(|s| s.vr == vr) {
            return Some(Known::State(k));
        }
        M::variables()
            .get(vr as usize)
            .filter(|v| v.causality == Causality::Input)
            .map(|_| Known::Input(vr as usize))
    }

    fn is_unknown(&self, vr: u32) -> bool {
        M::STATES.iter().any(|s| s.der_vr == vr)
            || M::variables()
                .get(vr as usize)
                .is_some_and(|v| v.causality == Causality::Output)
    }

    /// fmi2GetDirectionalDerivative: d(unknowns) = J · d(knowns) with unknowns among the state
    /// derivatives and outputs, knowns among the states and inputs, in the current modes: one
    /// evaluation of the model on dual numbers moving along the seed (forward-mode automatic
    /// differentiation), whatever the number of knowns.
    pub fn get_directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Status {
        let f = "fmi2GetDirectionalDerivative";
        if self.interface == Interface::CoSimulation {
            return self.error(&format!(
                "{f}: not provided in co-simulation (providesDirectionalDerivative = false in <CoSimulation>; true in <ModelExchange>)"
            ));
        }
        if let Err(s) = self.check_me(f, allowed::DIRECTIONAL_DERIVATIVE) {
            return s;
        }
        let mut seeds = Vec::with_capacity(knowns.len());
        for (&vr, &dv) in knowns.iter().zip(dv_known) {
            let Some(k) = self.known(vr) else {
                return self.error(&format!(
                    "{f}: known value reference {vr} is neither a continuous state nor an input"
                ));
            };
            if !dv.is_finite() {
                return self.error(&format!(
                    "{f}: dvKnown = {dv} for value reference {vr} is not finite"
                ));
            }
            seeds.push((k, dv));
        }
        if let Some(&vr) = unknowns.iter().find(|&&vr| !self.is_unknown(vr)) {
            return self.error(&format!(
                "{f}: unknown value reference {vr} is neither a state derivative nor an output"
            ));
        }
        let n = M::STATES.len();
        let (mut dx, mut d_reals) = (vec![0.0; n], vec![0.0; M::variables().len()]);
        for &(k, dv) in &seeds {
            // A known listed twice moves with the sum of its seeds (J is linear).
            match k {
                Known::State(i) => dx[i] += dv,
                Known::Input(vr) => d_reals[vr] += dv,
            }
        }
        let result = self.evaluate(f, |m| {
            let mut all = vec![0.0; M::variables().len()];
            m.directional_derivative(&dx, &d_reals, &mut all);
            for (o, &vr) in dv_unknown.iter_mut().zip(unknowns) {
                *o = all[vr as usize];
            }
        });
        if let Err(s) = result {
            return s;
        }
        self.finite(f, dv_unknown, |i| {
            format!("the derivative of value reference {}", unknowns[i])
        })
    }
}
