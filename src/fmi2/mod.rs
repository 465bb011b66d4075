//! The generic FMI 2.0 layer, co-simulation and model exchange. It knows the standard (call
//! order, value references, logging, FMU state) and nothing of hydraulics: a model plugs in
//! through [`Model`], the C ABI lives in `ffi.rs`, the only module with `unsafe` code.

pub mod declare;
pub mod description;
#[allow(unsafe_code)]
pub mod ffi;
pub mod instance;
mod log_categories;
pub mod state_blob;

/// A table the model builds once from its declarations, on first use, in static storage of a
/// size fixed at compile time: no heap, so a master that unloads the library leaks nothing.
pub struct Table<T: 'static, const N: usize>(std::sync::LazyLock<[T; N]>);

impl<T, const N: usize> Table<T, N> {
    pub const fn new(build: fn() -> [T; N]) -> Self {
        Table(std::sync::LazyLock::new(build))
    }
}

impl<T, const N: usize> std::ops::Deref for Table<T, N> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.0[..]
    }
}

/// An FMI 2.0 GUID, `{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}`, held without the heap.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Guid([u8; 38]);

impl Guid {
    /// The GUID of a 128-bit value.
    pub fn of(hi: u64, lo: u64) -> Self {
        let text = format!(
            "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
            hi >> 32,
            (hi >> 16) & 0xffff,
            hi & 0xffff,
            lo >> 48,
            lo & 0xffff_ffff_ffff
        );
        let mut b = [0u8; 38];
        b.copy_from_slice(text.as_bytes());
        Guid(b)
    }

    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.0).unwrap_or("")
    }
}

impl std::ops::Deref for Guid {
    type Target = str;
    fn deref(&self) -> &str {
        self.as_str()
    }
}

impl std::fmt::Display for Guid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::fmt::Debug for Guid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

pub use log_categories::LOG_CATEGORIES;

/// fmi2Status.
#[repr(i32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Input,
    Output,
    Parameter,
    /// Calculated, not an output: the continuous states and their derivatives.
    Local,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Continuous,
    Tunable,
    Fixed,
}

/// One Real variable of the model description (declared with `#[variable(...)]`).
#[derive(Clone, Copy, Debug)]
pub struct Variable {
    pub vr: u32,
    pub name: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    pub unit: &'static str,
    /// The display unit tools offer for it ("" for none).
    pub display_unit: &'static str,
    /// Start value (0 for calculated outputs).
    pub start: f64,
    pub min: f64,
    /// True when the limit is `value > min` rather than `value >= min`.
    pub min_exclusive: bool,
    pub max: f64,
    pub description: &'static str,
}

/// One continuous state of model exchange.
#[derive(Clone, Copy, Debug)]
pub struct StateVariable {
    /// Value references of the state and of its derivative (both [`Causality::Local`]).
    pub vr: u32,
    pub der_vr: u32,
    pub name: &'static str,
    /// The derivative's name, der(name), and description.
    pub der_name: &'static str,
    pub der_description: &'static str,
    /// Units of the state and of its time derivative.
    pub unit: &'static str,
    pub der_unit: &'static str,
    /// Magnitude at the default parameters (the XML's `nominal`), in the state's unit.
    pub nominal: f64,
    pub description: &'static str,
}

/// A DefaultExperiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Experiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub tolerance: f64,
    pub step_size: f64,
}

/// A variant FMU as declared (modelDescription/ServoCylinder.toml): the enumeration item its
/// GUID presets and the name prefixes of the variables it leaves out.
#[derive(Clone, Copy, Debug)]
pub struct VariantDecl {
    pub model_name: &'static str,
    pub preset_variable: &'static str,
    pub preset_item: &'static str,
    pub experiment: Experiment,
    pub hidden: &'static [&'static str],
    pub description: &'static str,
}

/// Which interface an instance serves (fmi2Type).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interface {
    ModelExchange,
    CoSimulation,
}

/// A variant FMU built from the same binary: its own modelDescription.xml (a subset of the
/// variables, its own DefaultExperiment) and GUID, and the enumeration values its GUID presets
/// at fmi2Instantiate.
#[derive(Clone, Copy, Debug)]
pub struct Variant {
    /// Its name, default experiment and the variables it leaves out, as declared.
    pub decl: VariantDecl,
    pub token: Guid,
    /// (Integer value reference, value) set at instantiation.
    pub enums: [(u32, i32); 1],
}

/// One Enumeration parameter (an FMI Integer): values 1..=items.len().
#[derive(Clone, Copy, Debug)]
pub struct EnumVariable {
    pub vr: u32,
    pub name: &'static str,
    pub type_name: &'static str,
    pub items: &'static [&'static str],
    /// What each item means, in item order.
    pub item_descriptions: &'static [&'static str],
    pub start: i32,
    pub description: &'static str,
}

impl EnumVariable {
    /// Why `value` is not one of the items.
    pub fn check(&self, value: i32) -> Result<(), String> {
        if value >= 1 && value as usize <= self.items.len() {
            return Ok(());
        }
        let list: Vec<String> = self
            .items
            .iter()
            .enumerate()
            .map(|(k, n)| format!("{} = {n}", k + 1))
            .collect();
        Err(format!(
            "{} = {value} is not an item of {}: {}",
            self.name,
            self.type_name,
            list.join(", ")
        ))
    }
}

impl Variable {
    /// Why `value` is not acceptable for this variable, naming the variable and the limit.
    pub fn check(&self, value: f64) -> Result<(), String> {
        let (n, u) = (self.name, self.unit);
        if !value.is_finite() {
            return Err(format!("{n} = {value} is not a finite number"));
        }
        if self.min_exclusive && value <= self.min {
            return Err(format!(
                "{n} = {value} {u} must be greater than {} {u}",
                self.min
            ));
        }
        if value < self.min {
            return Err(format!(
                "{n} = {value} {u} is below its minimum {} {u}",
                self.min
            ));
        }
        if value > self.max {
            return Err(format!(
                "{n} = {value} {u} is above its maximum {} {u}",
                self.max
            ));
        }
        Ok(())
    }
}

/// The variable table as Markdown (for the README; a test keeps the two equal).
pub fn variables_markdown(vars: &[Variable], enums: &[EnumVariable]) -> String {
    let mut s = String::from(
        "| name | causality | unit | start | min | max | description |\n|---|---|---|---|---|---|---|\n",
    );
    let lim = |x: f64| {
        if x.is_finite() {
            format!("{x}")
        } else {
            String::new()
        }
    };
    for v in vars {
        let start = if matches!(v.causality, Causality::Output | Causality::Local) {
            String::new()
        } else {
            format!("{}", v.start)
        };
        let min = if v.min_exclusive {
            format!("> {}", v.min)
        } else {
            lim(v.min)
        };
        s.push_str(&format!(
            "| `{}` | {:?} | {} | {start} | {min} | {} | {} |\n",
            v.name,
            v.causality,
            v.unit,
            lim(v.max),
            v.description
        ));
    }
    for e in enums {
        s.push_str(&format!(
            "| `{}` | Parameter | Integer ({}) | {} = `{}` | 1 | {} | {} |\n",
            e.name,
            e.type_name,
            e.start,
            e.items[(e.start - 1) as usize],
            e.items.len(),
            description::enum_description(e)
        ));
    }
    s
}

/// Receives (time, description) of each mode switch, when the master wants to see them.
pub type EventSink<'a> = Option<&'a mut dyn FnMut(f64, &str)>;

/// Why a step stopped short; the model stays at its last good point, at `Model::time`.
#[derive(Debug)]
pub struct StepFailure {
    pub message: String,
    /// The step spent the work bound of one fmi2DoStep
    /// ([`DO_STEP_WORK_BOUND`](instance::DO_STEP_WORK_BOUND)): the point reached is one the
    /// simulation can go on from. Otherwise it cannot continue.
    pub resumable: bool,
}

impl StepFailure {
    /// A failure the simulation cannot continue from.
    pub fn terminal(message: String) -> Self {
        StepFailure {
            message,
            resumable: false,
        }
    }
}

/// What a model must provide to be served by this layer.
pub trait Model: Sized + Send + 'static {
    const MODEL_IDENTIFIER: &'static str;
    /// The GUID, a hash of everything the model description declares.
    const INSTANTIATION_TOKEN: &'static std::sync::LazyLock<Guid>;
    /// Real variables, indexed by value reference.
    fn variables() -> &'static [Variable];
    /// Enumeration parameters, indexed by (Integer) value reference.
    fn enum_variables() -> &'static [EnumVariable];
    const DEFAULT_TOLERANCE: f64;
    /// Continuous states of model exchange, in state-vector order.
    const STATES: &'static [StateVariable];
    /// Event indicators of model exchange: (name, description).
    const EVENT_INDICATORS: &'static [(&'static str, &'static str)];
    /// Variant FMUs of this binary; fmi2Instantiate accepts their tokens too.
    fn variants() -> &'static [Variant];

    /// Builds the model from the variables' values (each already within its own limits):
    /// checks the constraints between variables and sets up the initial state at `start_time`.
    fn initialize(
        reals: &[f64],
        enums: &[i32],
        start_time: f64,
        tolerance: f64,
    ) -> Result<Self, String>;
    /// Writes the model's outputs into `reals`; they are finite.
    fn outputs(&self, reals: &mut [f64]);
    /// Writes the first time derivative of every output into `rates` (by value reference).
    fn output_derivatives(&self, rates: &mut [f64]);
    /// Takes new input values (and first derivatives, NaN where none was given) between
    /// steps, so that outputs read before the next step reflect them.
    fn set_inputs(&mut self, reals: &[f64], input_rates: &[f64]);
    /// Current model time \[s\].
    fn time(&self) -> f64;
    /// Advances from `time()` to `t_end` with the inputs found in `reals`, moving linearly at
    /// `input_rates` (by value reference; NaN where the master gave no derivative). `event` is
    /// told of mode switches when the master wants to see them.
    fn do_step(
        &mut self,
        reals: &[f64],
        input_rates: &[f64],
        t_end: f64,
        event: EventSink,
    ) -> Result<(), StepFailure>;
    /// True when the last `do_step` changed nothing the outputs depend on (it found the
    /// system at rest and skipped the integration), so the outputs computed before still hold.
    fn outputs_unchanged(&self) -> bool;
    // Model exchange: the master integrates the states; the model's modes stay frozen between
    // events, so within continuous time the derivatives are smooth functions of (t, x).
    /// Sets the model time \[s\] (fmi2SetTime); finite, checked by the caller.
    fn set_time(&mut self, t: f64);
    /// Copies the continuous states into `x` (`STATES.len()` long).
    fn continuous_states(&self, x: &mut [f64]);
    /// Takes the master's states (finite, `STATES.len()` long, checked by the caller). No mode
    /// changes: states past a switching surface wait for fmi2NewDiscreteStates.
    fn set_continuous_states(&mut self, x: &[f64]);
    /// dx/dt at the current (t, x, inputs) in the current modes; 0 for states that do not move
    /// in this configuration.
    fn state_derivatives(&self, dx: &mut [f64]);
    /// The directional derivative of every real variable the model computes (outputs, state
    /// derivatives; by value reference, 0 elsewhere) at the current (t, x, inputs) in the
    /// current modes, along the states moving at `dx_states` (state-vector order) and the
    /// inputs at `d_reals` (by value reference, 0 where not seeded). From the model's
    /// Jacobian, not a difference quotient.
    fn directional_derivative(&self, dx_states: &[f64], d_reals: &[f64], out: &mut [f64]);
    /// The event indicators (`EVENT_INDICATORS.len()` long): each changes sign where a mode
    /// switches or the right-hand side has a kink.
    fn event_indicators(&self, z: &mut [f64]);
    /// Nominal magnitudes of the states for the parameters in use (fixed after initialization).
    fn state_nominals(&self, nominals: &mut [f64]);
    /// Applies the switching rules at the current (t, x) (fmi2NewDiscreteStates), which may
    /// project states (v = 0 at a stop); `event` hears of each switch. True when a state value
    /// changed.
    fn update_discrete_states(&mut self, event: EventSink) -> bool;

    /// Appends the dynamic state (everything `initialize` does not rebuild from `reals`).
    fn save(&self, out: &mut state_blob::Writer);
    /// Restores what `save` wrote into a model freshly built by `initialize`; checks it.
    fn restore(&mut self, input: &mut state_blob::Reader) -> Result<(), String>;
}
