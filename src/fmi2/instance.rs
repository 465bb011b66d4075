//! One FMU instance: the FMI 2.0 state machines of co-simulation and model exchange, variable
//! access by value reference, logging and FMU state, for any [`Model`]. Safe code only;
//! `ffi.rs` calls in. The model-exchange functions are in `model_exchange.rs`.

mod model_exchange;

pub use model_exchange::EventInfo;

use super::state_blob::{Reader, Writer};
use super::{Causality, Interface, Model, Status, StepFailure, Variability, LOG_CATEGORIES};

/// The states of the FMI 2.0 state machines (co-simulation: StepComplete, StepFailed; model
/// exchange: EventMode, ContinuousTimeMode; the rest common), as bits for call masks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Phase {
    Instantiated = 1,
    InitializationMode = 2,
    StepComplete = 4,
    StepFailed = 8,
    Terminated = 16,
    Error = 32,
    EventMode = 64,
    ContinuousTimeMode = 128,
}

impl Phase {
    /// The phase an FMU state taken in `self` resumes in on an instance of `interface` that is
    /// in phase `now`: the model's state (time, states, modes) means the same to both. A
    /// co-simulation state, taken at a completed step where the modes are settled, continues
    /// in the receiver's own mode if that is Continuous-Time Mode and in Event Mode otherwise
    /// (a failed step as Terminated); a model-exchange state continues at a completed step.
    fn carried_to(self, interface: Interface, now: Phase) -> Phase {
        match (self, interface) {
            (Phase::StepComplete, Interface::ModelExchange) => match now {
                Phase::ContinuousTimeMode => Phase::ContinuousTimeMode,
                _ => Phase::EventMode,
            },
            (Phase::StepFailed, Interface::ModelExchange) => Phase::Terminated,
            (Phase::EventMode | Phase::ContinuousTimeMode, Interface::CoSimulation) => {
                Phase::StepComplete
            }
            (p, _) => p,
        }
    }

    fn from_u8(v: u8) -> Option<Phase> {
        [
            Phase::Instantiated,
            Phase::InitializationMode,
            Phase::StepComplete,
            Phase::StepFailed,
            Phase::Terminated,
            Phase::Error,
            Phase::EventMode,
            Phase::ContinuousTimeMode,
        ]
        .into_iter()
        .find(|p| *p as u8 == v)
    }
}

/// Masks of the phases in which each group of functions may be called (FMI 2.0 §4.2.4 for
/// co-simulation, the table of §3.2.3 for model exchange). A phase of one interface never
/// occurs in an instance of the other, so the common masks list both.
pub mod allowed {
    use super::Phase::*;
    const fn m(p: super::Phase) -> u8 {
        p as u8
    }
    pub const ANY: u8 = 0xff;
    pub const SETUP: u8 = m(Instantiated);
    pub const ENTER_INIT: u8 = m(Instantiated);
    pub const EXIT_INIT: u8 = m(InitializationMode);
    /// fmi2SetReal: in continuous time only continuous inputs (the parameters are fixed).
    pub const SET: u8 = SET_DISCRETE | m(ContinuousTimeMode);
    /// fmi2SetInteger/Boolean/String: discrete values change at events only.
    pub const SET_DISCRETE: u8 =
        m(Instantiated) | m(InitializationMode) | m(StepComplete) | m(EventMode);
    pub const GET: u8 = m(InitializationMode)
        | m(StepComplete)
        | m(StepFailed)
        | m(EventMode)
        | m(ContinuousTimeMode)
        | m(Terminated)
        | m(Error);
    pub const STATE: u8 = m(Instantiated) | GET;
    pub const DO_STEP: u8 = m(StepComplete);
    pub const TERMINATE: u8 =
        m(StepComplete) | m(StepFailed) | m(EventMode) | m(ContinuousTimeMode);
    pub const STATUS: u8 = m(StepComplete) | m(StepFailed) | m(Terminated) | m(Error);
    /// Co-simulation's fmi2SetRealInputDerivatives.
    pub const SET_INPUT_DERIVATIVES: u8 = m(Instantiated) | m(InitializationMode) | m(StepComplete);
    // Model exchange.
    pub const SET_TIME: u8 = m(EventMode) | m(ContinuousTimeMode);
    pub const SET_STATES: u8 = m(ContinuousTimeMode);
    pub const ENTER_EVENT_MODE: u8 = m(EventMode) | m(ContinuousTimeMode);
    pub const NEW_DISCRETE_STATES: u8 = m(EventMode);
    pub const ENTER_CONTINUOUS_TIME: u8 = m(EventMode);
    pub const COMPLETED_STEP: u8 = m(ContinuousTimeMode);
    /// fmi2GetContinuousStates, fmi2GetEventIndicators.
    pub const GET_STATES: u8 =
        m(InitializationMode) | m(EventMode) | m(ContinuousTimeMode) | m(Terminated) | m(Error);
    pub const GET_DERIVATIVES: u8 = m(EventMode) | m(ContinuousTimeMode) | m(Terminated) | m(Error);
    pub const GET_NOMINALS: u8 = m(Instantiated) | GET_DERIVATIVES;
    pub const DIRECTIONAL_DERIVATIVE: u8 = GET_STATES;
}

/// Receives every log line: (status, category, message).
pub type LogSink = Box<dyn Fn(Status, &str, &str) + Send>;

/// A decoded, checked FMU state.
pub struct Snapshot<M> {
    phase: Phase,
    start_time: f64,
    stop_time: Option<f64>,
    tolerance: Option<f64>,
    time: f64,
    terminated: bool,
    outputs_stale: bool,
    reals: Vec<f64>,
    input_rates: Vec<f64>,
    enums: Vec<i32>,
    model: Option<M>,
}

pub struct Instance<M: Model> {
    /// The interface this instance was instantiated for.
    pub interface: Interface,
    /// The model's Real variables, fetched once (the value-reference checks of every get and
    /// set read them).
    vars: &'static [super::Variable],
    log_sink: Option<LogSink>,
    /// Per category of [`LOG_CATEGORIES`]: its messages reach the master (see
    /// [`Self::set_debug_logging`]).
    categories: Vec<bool>,
    pub phase: Phase,
    reals: Vec<f64>,
    /// First derivatives of the inputs set by fmi2SetRealInputDerivatives (by VR); NaN
    /// where the master gave none since the input's last fmi2SetReal.
    input_rates: Vec<f64>,
    /// Scratch for fmi2GetRealOutputDerivatives (no allocation per call).
    output_rates: Vec<f64>,
    /// Scratch for recomputed outputs, taken only when all are finite (no allocation per call).
    scratch: Vec<f64>,
    /// The value references from the first to the last variable the model computes (outputs
    /// and locals): the only ones a step can turn non-finite, as every value set is checked.
    computed: std::ops::Range<usize>,
    enums: Vec<i32>,
    model: Option<M>,
    start_time: f64,
    stop_time: Option<f64>,
    tolerance: Option<f64>,
    /// The communication point the master is at.
    time: f64,
    terminated: bool,
    /// Outputs in `reals` are stale (parameters changed in initialization mode).
    outputs_stale: bool,
    /// Directory of the FMU's resources, decoded from the URI given at instantiation.
    pub resource_dir: Option<String>,
}

fn start_values<M: Model>() -> Vec<f64> {
    M::variables().iter().map(|v| v.start).collect()
}

/// The value reference of the first non-finite value (the values are indexed by value
/// reference). The common all-finite case is one branch-free pass the compiler vectorises.
fn first_non_finite(reals: &[f64]) -> Option<usize> {
    // v · 0 is ±0 for a finite v and NaN otherwise, so sums of it stay 0 until a value is not
    // finite: two instructions per value, in eight independent lanes the compiler vectorises.
    let mut lanes = [0.0f64; 8];
    let chunks = reals.chunks_exact(8);
    let mut sum: f64 = chunks.remainder().iter().map(|v| v * 0.0).sum();
    for chunk in chunks {
        for (lane, v) in lanes.iter_mut().zip(chunk) {
            *lane += v * 0.0;
        }
    }
    sum += lanes.iter().sum::<f64>();
    if sum == 0.0 {
        return None;
    }
    reals.iter().position(|v| !v.is_finite())
}

/// From the first to the last value reference of an output or local (empty if none).
fn computed_span<M: Model>() -> std::ops::Range<usize> {
    let computed =
        |v: &super::Variable| matches!(v.causality, Causality::Output | Causality::Local);
    let vars = M::variables().iter();
    match (
        vars.clone().position(computed),
        vars.clone().rposition(computed),
    ) {
        (Some(a), Some(b)) => a..b + 1,
        _ => 0..0,
    }
}

fn enum_start_values<M: Model>() -> Vec<i32> {
    M::enum_variables().iter().map(|v| v.start).collect()
}

/// The category of [`LOG_CATEGORIES`] that stands for all of them in fmi2SetDebugLogging.
const LOG_ALL: &str = "logAll";

/// The categories of debug output: enabled at fmi2Instantiate only with loggingOn.
const DEBUG_CATEGORIES: &[&str] = &["logEvents", LOG_ALL];

/// The finest relative tolerance the integrator is asked to honour.
pub const MIN_TOLERANCE: f64 = 1e-12;

/// The most work one fmi2DoStep does, in internal step attempts (accepted, rejected and the
/// trials that locate events), however long the step; a model's own budget for a short step
/// may be lower. Past it the model stops at the last point it reached and the step returns
/// fmi2Discard, from which the master can go on. A count, not a clock, so that a run is
/// deterministic; the README (Robustness) gives the measurements behind it.
pub const DO_STEP_WORK_BOUND: u64 = 100_000;

/// Relative closeness of two communication points: float noise such as 1/60 s steps summed
/// by the master must not be mistaken for a skipped or repeated step.
pub fn is_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-3)
}

/// Decodes a `file:` resource URI (`file:///p`, `file:/p`, `file://localhost/p`, `%xx`).
pub fn decode_file_uri(uri: &str) -> Option<String> {
    let rest = uri.strip_prefix("file:")?;
    let path = if let Some(r) = rest.strip_prefix("//") {
        let slash = r.find('/')?;
        let host = &r[..slash];
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return None;
        }
        &r[slash..]
    } else {
        rest
    };
    let bytes = path.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

impl<M: Model> Instance<M> {
    /// fmi2Instantiate's checks: the token must be this model's.
    pub fn new(
        interface: Interface,
        token: &str,
        resource_uri: Option<&str>,
        log_sink: Option<LogSink>,
        logging_on: bool,
    ) -> Result<Self, (Option<LogSink>, String)> {
        let presets: &[(u32, i32)] = if token == M::INSTANTIATION_TOKEN.as_str() {
            &[]
        } else if let Some(v) = M::variants().iter().find(|v| v.token.as_str() == token) {
            &v.enums
        } else {
            return Err((
                log_sink,
                format!(
                    "fmi2Instantiate: GUID {token} does not match this FMU's {}; the modelDescription.xml and the binary come from different builds",
                    M::INSTANTIATION_TOKEN.as_str()
                ),
            ));
        };
        let mut enums = enum_start_values::<M>();
        for &(vr, value) in presets {
            enums[vr as usize] = value;
        }
        let inst = Instance {
            interface,
            vars: M::variables(),
            log_sink,
            // Errors, warnings and discards are not debug output: on from the start.
            categories: LOG_CATEGORIES
                .iter()
                .map(|(name, _)| logging_on || !DEBUG_CATEGORIES.contains(name))
                .collect(),
            phase: Phase::Instantiated,
            reals: start_values::<M>(),
            input_rates: vec![f64::NAN; M::variables().len()],
            output_rates: vec![0.0; M::variables().len()],
            scratch: vec![0.0; M::variables().len()],
            computed: computed_span::<M>(),
            enums,
            model: None,
            start_time: 0.0,
            stop_time: None,
            tolerance: None,
            time: 0.0,
            terminated: false,
            outputs_stale: true,
            resource_dir: resource_uri.and_then(decode_file_uri),
        };
        if let (Some(uri), None) = (resource_uri, &inst.resource_dir) {
            inst.log(Status::Warning, "logStatusWarning", &format!("resource location {uri} is not a local file URI; resources are not used by this model"));
        }
        Ok(inst)
    }

    fn category_on(&self, category: &str) -> bool {
        LOG_CATEGORIES
            .iter()
            .position(|(n, _)| *n == category)
            .is_none_or(|i| self.categories[i])
    }

    /// A message reaches the master when its category is enabled, whatever its status.
    pub fn log(&self, status: Status, category: &str, message: &str) {
        let Some(sink) = &self.log_sink else { return };
        if self.category_on(category) {
            sink(status, category, message);
        }
    }

    pub fn error(&self, message: &str) -> Status {
        self.log(Status::Error, "logStatusError", message);
        Status::Error
    }

    /// The state-mask check every function starts with.
    pub fn check_phase(&self, function: &str, mask: u8) -> Result<(), Status> {
        if self.phase as u8 & mask == 0 {
            return Err(self.error(&format!(
                "{function}: illegal call sequence: not allowed in state {:?}",
                self.phase
            )));
        }
        Ok(())
    }

    /// The check of a function of one interface: refused on an instance of the other.
    pub fn check_interface(
        &self,
        function: &str,
        interface: Interface,
        mask: u8,
    ) -> Result<(), Status> {
        if self.interface != interface {
            return Err(self.error(&format!(
                "{function}: illegal call: a {interface:?} function, and this instance was instantiated for {:?}",
                self.interface
            )));
        }
        self.check_phase(function, mask)
    }

    /// [`check_interface`](Self::check_interface) for co-simulation.
    pub fn check_cs(&self, function: &str, mask: u8) -> Result<(), Status> {
        self.check_interface(function, Interface::CoSimulation, mask)
    }

    /// fmi2SetDebugLogging: enables (`on`) or disables each category named, every category
    /// when none is named or `logAll` is (it stands for all of them); the others stay as they
    /// were. A name that is not a category refuses the whole call and changes nothing.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Status {
        let mut named = Vec::with_capacity(categories.len());
        for c in categories {
            match LOG_CATEGORIES.iter().position(|(n, _)| n == c) {
                Some(i) => named.push(i),
                None => {
                    let known: Vec<&str> = LOG_CATEGORIES.iter().map(|c| c.0).collect();
                    return self.error(&format!(
                        "fmi2SetDebugLogging: unknown log category {c:?}; known: {}; nothing was changed",
                        known.join(", ")
                    ));
                }
            }
        }
        let all = named.is_empty() || named.iter().any(|&i| LOG_CATEGORIES[i].0 == LOG_ALL);
        for (i, enabled) in self.categories.iter_mut().enumerate() {
            if all || named.contains(&i) {
                *enabled = on;
            }
        }
        Status::Ok
    }

    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Status {
        if let Err(s) = self.check_phase("fmi2SetupExperiment", allowed::SETUP) {
            return s;
        }
        if let Some(t) = tolerance {
            // Below 1e-12 a double-precision integrator cannot honour the request: it would
            // grind through ever smaller steps (found by fuzzing) instead of saying so.
            if !(t.is_finite() && (MIN_TOLERANCE..1.0).contains(&t)) {
                return self.error(&format!(
                    "fmi2SetupExperiment: tolerance = {t} must lie in [{MIN_TOLERANCE:e}, 1)"
                ));
            }
        }
        if !start.is_finite() {
            return self.error(&format!(
                "fmi2SetupExperiment: startTime = {start} is not finite"
            ));
        }
        if let Some(s) = stop {
            if !(s.is_finite() && s >= start) {
                return self.error(&format!("fmi2SetupExperiment: stopTime = {s} must be finite and not before startTime = {start}"));
            }
        }
        self.tolerance = tolerance;
        self.start_time = start;
        self.stop_time = stop;
        self.time = start;
        Status::Ok
    }

    pub fn enter_initialization_mode(&mut self) -> Status {
        if let Err(s) = self.check_phase("fmi2EnterInitializationMode", allowed::ENTER_INIT) {
            return s;
        }
        self.phase = Phase::InitializationMode;
        self.outputs_stale = true;
        Status::Ok
    }

    fn build_model(&self) -> Result<M, String> {
        let tol = self.tolerance.unwrap_or(M::DEFAULT_TOLERANCE);
        M::initialize(&self.reals, &self.enums, self.start_time, tol)
    }

    pub fn exit_initialization_mode(&mut self) -> Status {
        if let Err(s) = self.check_phase("fmi2ExitInitializationMode", allowed::EXIT_INIT) {
            return s;
        }
        match self.build_model() {
            Ok(model) => {
                model.outputs(&mut self.reals);
                self.model = Some(model);
                self.outputs_stale = false;
                self.time = self.start_time;
                self.terminated = false;
                // Model exchange starts with the initial event iteration.
                self.phase = match self.interface {
                    Interface::CoSimulation => Phase::StepComplete,
                    Interface::ModelExchange => Phase::EventMode,
                };
                Status::Ok
            }
            // Stay in initialization mode: the master may correct the parameters and retry.
            Err(e) => self.error(&format!("fmi2ExitInitializationMode: {e}")),
        }
    }

    pub fn terminate(&mut self) -> Status {
        if let Err(s) = self.check_phase("fmi2Terminate", allowed::TERMINATE) {
            return s;
        }
        self.phase = Phase::Terminated;
        Status::Ok
    }

    pub fn reset(&mut self) -> Status {
        self.phase = Phase::Instantiated;
        self.reals = start_values::<M>();
        self.input_rates.iter_mut().for_each(|r| *r = f64::NAN);
        self.enums = enum_start_values::<M>();
        self.model = None;
        self.start_time = 0.0;
        self.stop_time = None;
        self.tolerance = None;
        self.time = 0.0;
        self.terminated = false;
        self.outputs_stale = true;
        Status::Ok
    }

    fn unknown_vr(&self, function: &str, kind: &str, vr: u32) -> Status {
        self.error(&format!(
            "{function}: no {kind} variable has value reference {vr}"
        ))
    }

    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Status {
        if let Err(s) = self.check_phase("fmi2GetReal", allowed::GET) {
            return s;
        }
        if self.outputs_stale && vrs.iter().any(|&vr| self.is_calculated(vr)) {
            if let Err(e) = self.refresh_outputs() {
                return self.error(&format!("fmi2GetReal: outputs cannot be computed: {e}"));
            }
        }
        for (&vr, out) in vrs.iter().zip(values.iter_mut()) {
            match self.reals.get(vr as usize) {
                Some(&v) => *out = v,
                None => return self.unknown_vr("fmi2GetReal", "Real", vr),
            }
        }
        // Never a non-finite value with fmi2OK (after a step failed on one, for instance).
        if let Some((&vr, v)) = vrs.iter().zip(values.iter()).find(|(_, v)| !v.is_finite()) {
            let name = self.vars[vr as usize].name;
            return self.error(&format!(
                "fmi2GetReal: {name} = {v} is not finite (the last step failed)"
            ));
        }
        Status::Ok
    }

    /// Outputs and the local states and derivatives: computed by the model.
    fn is_calculated(&self, vr: u32) -> bool {
        self.vars
            .get(vr as usize)
            .is_some_and(|v| matches!(v.causality, Causality::Output | Causality::Local))
    }

    /// All values are checked before any is applied: a refused call changes nothing.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        if let Err(s) = self.check_phase("fmi2SetReal", allowed::SET) {
            return s;
        }
        let initializing = matches!(self.phase, Phase::Instantiated | Phase::InitializationMode);
        for (&vr, &value) in vrs.iter().zip(values) {
            let Some(var) = self.vars.get(vr as usize) else {
                return self.unknown_vr("fmi2SetReal", "Real", vr);
            };
            let settable = match var.causality {
                Causality::Output | Causality::Local => false,
                Causality::Input => true,
                Causality::Parameter => initializing || var.variability == Variability::Tunable,
            };
            if !settable {
                let why = if var.causality == Causality::Output {
                    "it is an output".to_string()
                } else if var.causality == Causality::Local {
                    "it is a calculated state or derivative (model exchange sets states with fmi2SetContinuousStates)".to_string()
                } else {
                    format!(
                        "it is a fixed parameter and the instance is in state {:?}",
                        self.phase
                    )
                };
                return self.error(&format!(
                    "fmi2SetReal: {} (vr {vr}) cannot be set: {why}",
                    var.name
                ));
            }
            if let Err(e) = var.check(value) {
                return self.error(&format!("fmi2SetReal: refused {e}; nothing was set"));
            }
        }
        for (&vr, &value) in vrs.iter().zip(values) {
            let slot = &mut self.reals[vr as usize];
            // Outputs depend on the inputs at once (u_valve, F_f, F_rod, the imposed motion):
            // a changed value makes them stale; setting the same value again costs nothing.
            if slot.to_bits() != value.to_bits() {
                *slot = value;
                self.outputs_stale = true;
            }
            // A new value comes without a derivative until the master gives one.
            self.input_rates[vr as usize] = f64::NAN;
        }
        if initializing {
            self.outputs_stale = true;
        }
        Status::Ok
    }

    /// Recomputes the outputs for the current parameters and inputs: in initialization mode
    /// from a model built for the purpose, afterwards from the model with its inputs updated.
    /// A non-finite result leaves the previous values in place (model exchange lets the master
    /// set any finite state, and an FMU state saved afterwards must stay restorable).
    // Out of line: it may build a model on the stack, and inlined into fmi2GetReal that frame
    // (and its stack probes) would be paid by every call, also when nothing is stale.
    #[inline(never)]
    #[cold]
    fn refresh_outputs(&mut self) -> Result<(), String> {
        let mut fresh = std::mem::take(&mut self.scratch);
        fresh.clone_from(&self.reals);
        let computed = match self.model.as_mut() {
            Some(m) if self.phase != Phase::InitializationMode => {
                m.set_inputs(&self.reals, &self.input_rates);
                m.outputs(&mut fresh);
                Ok(())
            }
            _ => self.build_model().map(|m| m.outputs(&mut fresh)),
        };
        let result = computed.and_then(|()| match first_non_finite(&fresh) {
            Some(vr) => Err(format!("{} = {}", self.vars[vr].name, fresh[vr])),
            None => Ok(()),
        });
        if result.is_ok() {
            std::mem::swap(&mut self.reals, &mut fresh);
            self.outputs_stale = false;
        }
        self.scratch = fresh;
        result
    }

    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Status {
        if let Err(s) = self.check_phase("fmi2GetInteger", allowed::GET) {
            return s;
        }
        for (&vr, out) in vrs.iter().zip(values.iter_mut()) {
            match self.enums.get(vr as usize) {
                Some(&v) => *out = v,
                None => return self.unknown_vr("fmi2GetInteger", "Integer", vr),
            }
        }
        Status::Ok
    }

    /// Enumeration parameters are structural: settable before initialization ends only.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        if let Err(s) = self.check_phase("fmi2SetInteger", allowed::SET_DISCRETE) {
            return s;
        }
        let initializing = matches!(self.phase, Phase::Instantiated | Phase::InitializationMode);
        for (&vr, &value) in vrs.iter().zip(values) {
            let Some(var) = M::enum_variables().get(vr as usize) else {
                return self.unknown_vr("fmi2SetInteger", "Integer", vr);
            };
            if !initializing {
                return self.error(&format!(
                    "fmi2SetInteger: {} (vr {vr}) cannot be set: it is a fixed parameter and the instance is in state {:?}",
                    var.name, self.phase
                ));
            }
            if let Err(e) = var.check(value) {
                return self.error(&format!("fmi2SetInteger: refused {e}; nothing was set"));
            }
        }
        for (&vr, &value) in vrs.iter().zip(values) {
            self.enums[vr as usize] = value;
        }
        self.outputs_stale = true;
        Status::Ok
    }

    /// fmi2Get/SetBoolean, String: this model has no such variables, so any value reference
    /// is unknown; an empty request is fine.
    pub fn no_such_variables(&self, function: &str, kind: &str, vrs: &[u32], mask: u8) -> Status {
        if let Err(s) = self.check_phase(function, mask) {
            return s;
        }
        match vrs.first() {
            Some(&vr) => self.unknown_vr(function, kind, vr),
            None => Status::Ok,
        }
    }

    /// fmi2SetRealInputDerivatives: first-order derivatives of inputs for the next steps.
    pub fn set_input_derivatives(&mut self, vrs: &[u32], orders: &[i32], values: &[f64]) -> Status {
        let f = "fmi2SetRealInputDerivatives";
        if let Err(s) = self.check_cs(f, allowed::SET_INPUT_DERIVATIVES) {
            return s;
        }
        for ((&vr, &order), &value) in vrs.iter().zip(orders).zip(values) {
            let Some(var) = self.vars.get(vr as usize) else {
                return self.unknown_vr(f, "Real", vr);
            };
            if var.causality != Causality::Input {
                return self.error(&format!("{f}: {} (vr {vr}) is not an input", var.name));
            }
            if order != 1 {
                return self.error(&format!(
                    "{f}: order {order} for {} is not supported; this FMU interpolates inputs to first order",
                    var.name
                ));
            }
            if !value.is_finite() {
                return self.error(&format!(
                    "{f}: refused d{}/dt = {value}; nothing was set",
                    var.name
                ));
            }
        }
        for (&vr, &value) in vrs.iter().zip(values) {
            self.input_rates[vr as usize] = value;
        }
        Status::Ok
    }

    /// fmi2GetRealOutputDerivatives: first time derivatives of outputs, from the model.
    pub fn get_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Status {
        let f = "fmi2GetRealOutputDerivatives";
        if let Err(s) = self.check_cs(f, allowed::STATUS) {
            return s;
        }
        for (&vr, &order) in vrs.iter().zip(orders) {
            let Some(var) = self.vars.get(vr as usize) else {
                return self.unknown_vr(f, "Real", vr);
            };
            if var.causality != Causality::Output || order != 1 {
                return self.error(&format!(
                    "{f}: {} (vr {vr}) order {order}: only first derivatives of outputs are provided (maxOutputDerivativeOrder = 1)",
                    var.name
                ));
            }
        }
        let Some(model) = self.model.as_mut() else {
            return self.error(&format!("{f}: no model (internal error)"));
        };
        model.set_inputs(&self.reals, &self.input_rates);
        model.output_derivatives(&mut self.output_rates);
        for (&vr, out) in vrs.iter().zip(values.iter_mut()) {
            *out = self.output_rates[vr as usize];
        }
        if values.iter().any(|v| !v.is_finite()) {
            return self.error(&format!("{f}: a derivative is not finite"));
        }
        Status::Ok
    }

    /// True when mode switches are worth describing: someone listens to logEvents.
    fn wants_events(&self) -> bool {
        self.log_sink.is_some() && self.category_on("logEvents")
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Status {
        if let Err(s) = self.check_cs("fmi2DoStep", allowed::DO_STEP) {
            return s;
        }
        if !(h.is_finite() && h > 0.0) {
            return self.error(&format!(
                "fmi2DoStep: communicationStepSize = {h} must be positive and finite"
            ));
        }
        if !t.is_finite() || !is_close(t, self.time) {
            return self.error(&format!(
                "fmi2DoStep: currentCommunicationPoint = {t} s does not match the FMU time {} s",
                self.time
            ));
        }
        let t_end = t + h;
        if !(t_end.is_finite() && t_end > t) {
            return self.error(&format!(
                "fmi2DoStep: currentCommunicationPoint + communicationStepSize = {t} + {h} s \
                 is {t_end} s: time must stay finite and advance"
            ));
        }
        if let Some(stop) = self.stop_time {
            if t_end > stop && !is_close(t_end, stop) {
                return self.error(&format!(
                    "fmi2DoStep: step to {t_end} s goes past stopTime = {stop} s"
                ));
            }
        }
        let want_events = self.wants_events();
        let Some(model) = self.model.as_mut() else {
            return self.error("fmi2DoStep: no model (internal error)");
        };
        let mut lines: Vec<String> = Vec::new();
        let mut sink = |te: f64, what: &str| lines.push(format!("t = {te:.9} s: {what}"));
        let mut result = model.do_step(
            &self.reals,
            &self.input_rates,
            t_end,
            if want_events { Some(&mut sink) } else { None },
        );
        if self.outputs_stale || !model.outputs_unchanged() {
            model.outputs(&mut self.reals);
        }
        self.outputs_stale = false;
        let reached = model.time();
        for l in &lines {
            self.log(Status::Ok, "logEvents", l);
        }
        // Never a NaN with fmi2OK, whatever the model did.
        let span = self.computed.clone();
        if let Some(vr) = first_non_finite(&self.reals[span.clone()]).map(|k| span.start + k) {
            let (name, value) = (self.vars[vr].name, self.reals[vr]);
            result = Err(StepFailure::terminal(format!(
                "output {name} became {value}"
            )));
        }
        match result {
            Ok(()) => {
                self.time = t_end;
                Status::Ok
            }
            // A point the model can go on from: the instance stays at a completed step there.
            Err(f) if f.resumable => {
                self.time = reached;
                self.log(
                    Status::Discard,
                    "logStatusDiscard",
                    &format!("fmi2DoStep: step from {t} s to {t_end} s stopped at {reached} s: {}; continue with fmi2DoStep from fmi2LastSuccessfulTime = {reached} s in shorter steps, or restore an FMU state (fmi2Terminated = false)", f.message),
                );
                Status::Discard
            }
            Err(f) => {
                self.time = reached;
                self.terminated = true;
                self.phase = Phase::StepFailed;
                self.log(
                    Status::Discard,
                    "logStatusDiscard",
                    &format!("fmi2DoStep: step from {t} s to {t_end} s stopped at {reached} s: {}; the simulation cannot continue (fmi2Terminated = true)", f.message),
                );
                Status::Discard
            }
        }
    }

    /// The model, once initialized (for diagnostics such as solver statistics).
    pub fn model(&self) -> Option<&M> {
        self.model.as_ref()
    }

    pub fn last_successful_time(&self) -> f64 {
        self.time
    }

    pub fn terminated(&self) -> bool {
        self.terminated
    }

    /// The whole instance (phase, experiment, variables, model state) as a checked blob.
    pub fn save_state(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.u8(self.phase as u8);
        w.f64(self.start_time);
        w.opt_f64(self.stop_time);
        w.opt_f64(self.tolerance);
        w.f64(self.time);
        w.u8(self.terminated as u8);
        w.u8(self.outputs_stale as u8);
        w.f64s(&self.reals);
        w.f64s(&self.input_rates);
        w.u32(self.enums.len() as u32);
        self.enums.iter().for_each(|&e| w.u32(e as u32));
        match &self.model {
            Some(m) => {
                w.u8(1);
                m.save(&mut w);
            }
            None => w.u8(0),
        }
        w.finish(M::INSTANTIATION_TOKEN)
    }

    /// Decodes and checks a blob from [`Self::save_state`] (of this or another instance of the same
    /// model) without touching the instance.
    pub fn decode_state(blob: &[u8]) -> Result<Snapshot<M>, String> {
        let mut r = Reader::open(blob, M::INSTANTIATION_TOKEN)?;
        let phase = Phase::from_u8(r.u8()?).ok_or("state blob holds an unknown FMI state")?;
        let start_time = r.finite("start time")?;
        let stop_time = r.opt_f64()?;
        let tolerance = r.opt_f64()?;
        let time = r.finite("time")?;
        let terminated = r.u8()? != 0;
        let outputs_stale = r.u8()? != 0;
        let reals = r.f64s(M::variables().len())?;
        let input_rates = r.f64s(M::variables().len())?;
        if input_rates.iter().any(|v| v.is_infinite()) {
            return Err("state blob holds a non-finite input derivative".into());
        }
        for (var, &value) in M::variables().iter().zip(&reals) {
            if matches!(var.causality, Causality::Output | Causality::Local) {
                if !value.is_finite() {
                    return Err(format!(
                        "state blob: calculated variable {} = {value} is not finite",
                        var.name
                    ));
                }
            } else {
                var.check(value).map_err(|e| format!("state blob: {e}"))?;
            }
        }
        if stop_time.is_some_and(|s| !s.is_finite())
            || tolerance.is_some_and(|t| !(MIN_TOLERANCE..1.0).contains(&t))
        {
            return Err("state blob holds an invalid stop time or tolerance".into());
        }
        let n_enums = r.u32()? as usize;
        if n_enums != M::enum_variables().len() {
            return Err(format!(
                "state blob holds {n_enums} enumerations where {} are expected",
                M::enum_variables().len()
            ));
        }
        let mut enums = Vec::with_capacity(n_enums);
        for var in M::enum_variables().iter() {
            let e = r.u32()? as i32;
            var.check(e).map_err(|e| format!("state blob: {e}"))?;
            enums.push(e);
        }
        let model = match r.u8()? {
            0 => None,
            1 => {
                let mut m = M::initialize(
                    &reals,
                    &enums,
                    start_time,
                    tolerance.unwrap_or(M::DEFAULT_TOLERANCE),
                )
                .map_err(|e| format!("state blob: {e}"))?;
                m.restore(&mut r)?;
                Some(m)
            }
            _ => return Err("state blob holds an invalid model flag".into()),
        };
        r.end()?;
        let needs_model = matches!(
            phase,
            Phase::StepComplete
                | Phase::StepFailed
                | Phase::Terminated
                | Phase::EventMode
                | Phase::ContinuousTimeMode
        );
        if needs_model && model.is_none() {
            return Err(format!(
                "state blob in state {phase:?} carries no model state"
            ));
        }
        if let Some(m) = &model {
            if m.time() != time || time < start_time {
                return Err(format!(
                    "state blob: model time {} s, instance time {time} s and start time \
                     {start_time} s are inconsistent",
                    m.time()
                ));
            }
        }
        Ok(Snapshot {
            phase,
            start_time,
            stop_time,
            tolerance,
            time,
            terminated,
            outputs_stale,
            reals,
            input_rates,
            enums,
            model,
        })
    }

    /// Restores a blob from [`Self::save_state`]; on any error the instance is left unchanged.
    pub fn restore_state(&mut self, blob: &[u8]) -> Result<(), String> {
        let s = Self::decode_state(blob)?;
        self.phase = s.phase.carried_to(self.interface, self.phase);
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.tolerance = s.tolerance;
        self.time = s.time;
        self.terminated = s.terminated;
        self.outputs_stale = s.outputs_stale;
        self.reals = s.reals;
        self.input_rates = s.input_rates;
        self.enums = s.enums;
        self.model = s.model;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::fmi2::{EnumVariable, EventSink, Guid, Table, Variable};
    use std::sync::LazyLock;

    #[test]
    fn every_non_finite_value_is_found_wherever_it_is() {
        for n in [0, 1, 7, 8, 9, 214] {
            let finite: Vec<f64> = (0..n).map(|k| (k as f64 - 3.0) * 1e300).collect();
            assert_eq!(first_non_finite(&finite), None, "n = {n}");
            for k in 0..n {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut v = finite.clone();
                    v[k] = bad;
                    v[n - 1 - (n - 1 - k) / 2] = if k == n - 1 { bad } else { 1.0 };
                    assert_eq!(first_non_finite(&v), Some(k), "n = {n}, k = {k}, {bad}");
                }
            }
        }
    }

    /// A model whose output turns NaN after t = 0.5 s: the layer must not pass it on as OK.
    struct Faulty {
        t: f64,
    }
    const FAULTY_VARS: &[Variable] = &[Variable {
        vr: 0,
        name: "out",
        causality: Causality::Output,
        variability: Variability::Continuous,
        unit: "1",
        display_unit: "",
        start: 0.0,
        min: f64::NEG_INFINITY,
        min_exclusive: false,
        max: f64::INFINITY,
        description: "",
    }];
    static FAULTY_TABLE: Table<Variable, 1> = Table::new(|| [FAULTY_VARS[0]]);
    static NO_ENUMS: Table<EnumVariable, 0> = Table::new(|| []);
    static NO_VARIANTS: Table<crate::fmi2::Variant, 0> = Table::new(|| []);
    static FAULTY_TOKEN: LazyLock<Guid> = LazyLock::new(|| Guid::of(0xfa, 0x17));
    impl Model for Faulty {
        const MODEL_IDENTIFIER: &'static str = "Faulty";
        const INSTANTIATION_TOKEN: &'static LazyLock<Guid> = &FAULTY_TOKEN;
        fn variables() -> &'static [Variable] {
            &FAULTY_TABLE
        }
        fn enum_variables() -> &'static [EnumVariable] {
            &NO_ENUMS
        }
        fn variants() -> &'static [crate::fmi2::Variant] {
            &NO_VARIANTS
        }
        const DEFAULT_TOLERANCE: f64 = 1e-6;
        // No states: model exchange serves it as a pure function of time.
        const STATES: &'static [crate::fmi2::StateVariable] = &[];
        const EVENT_INDICATORS: &'static [(&'static str, &'static str)] = &[];
        fn initialize(_: &[f64], _: &[i32], t: f64, _: f64) -> Result<Self, String> {
            Ok(Faulty { t })
        }
        fn set_time(&mut self, t: f64) {
            self.t = t;
        }
        fn continuous_states(&self, _: &mut [f64]) {}
        fn set_continuous_states(&mut self, _: &[f64]) {}
        fn state_derivatives(&self, _: &mut [f64]) {}
        fn directional_derivative(&self, _: &[f64], _: &[f64], _: &mut [f64]) {}
        fn outputs_unchanged(&self) -> bool {
            false
        }
        fn event_indicators(&self, _: &mut [f64]) {}
        fn state_nominals(&self, _: &mut [f64]) {}
        fn update_discrete_states(&mut self, _: EventSink) -> bool {
            false
        }
        fn outputs(&self, r: &mut [f64]) {
            r[0] = if self.t > 0.5 { f64::NAN } else { self.t };
        }
        fn output_derivatives(&self, r: &mut [f64]) {
            r[0] = 1.0;
        }
        fn set_inputs(&mut self, _: &[f64], _: &[f64]) {}
        fn time(&self) -> f64 {
            self.t
        }
        fn do_step(
            &mut self,
            _: &[f64],
            _: &[f64],
            t_end: f64,
            _: EventSink,
        ) -> Result<(), StepFailure> {
            self.t = t_end;
            Ok(())
        }
        fn save(&self, w: &mut Writer) {
            w.f64(self.t);
        }
        fn restore(&mut self, r: &mut Reader) -> Result<(), String> {
            self.t = r.finite("t")?;
            Ok(())
        }
    }

    #[test]
    fn a_non_finite_output_is_a_discard_with_terminated_never_ok() {
        let logged = std::sync::Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
        let sink_log = logged.clone();
        let sink: LogSink = Box::new(move |_, _, m| sink_log.lock().unwrap().push(m.to_string()));
        let mut inst = Instance::<Faulty>::new(
            Interface::CoSimulation,
            FAULTY_TOKEN.as_str(),
            None,
            Some(sink),
            false,
        )
        .map_err(|e| e.1)
        .unwrap();
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        let mut t = 0.0;
        let mut last = Status::Ok;
        while last == Status::Ok {
            last = inst.do_step(t, 0.1);
            t += 0.1;
        }
        assert_eq!(last, Status::Discard);
        assert!(inst.terminated());
        assert_eq!(inst.phase, Phase::StepFailed);
        assert!(logged
            .lock()
            .unwrap()
            .last()
            .unwrap()
            .contains("output out became NaN"));
        assert_eq!(
            inst.do_step(t, 0.1),
            Status::Error,
            "no stepping on after a failed step"
        );
        assert_eq!(inst.terminate(), Status::Ok);
    }

    #[test]
    fn resource_uris_are_decoded() {
        assert_eq!(
            decode_file_uri("file:///tmp/Servo%20Cylinder/resources").as_deref(),
            Some("/tmp/Servo Cylinder/resources")
        );
        assert_eq!(decode_file_uri("file:/tmp/r").as_deref(), Some("/tmp/r"));
        assert_eq!(
            decode_file_uri("file://localhost/tmp/r").as_deref(),
            Some("/tmp/r")
        );
        assert_eq!(decode_file_uri("file://elsewhere/tmp/r"), None);
        assert_eq!(decode_file_uri("http://host/r"), None);
        assert_eq!(decode_file_uri("file:///bad%zz"), None);
    }

    #[test]
    fn communication_points_compare_relatively() {
        let mut t = 0.0;
        for _ in 0..600 {
            t += 1.0 / 60.0;
        }
        assert!(t != 10.0 && is_close(t, 10.0));
        assert!(!is_close(10.0, 10.0 + 1e-3));
    }
}
