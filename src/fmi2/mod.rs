//! The generic FMI 2.0 co-simulation layer. It knows the standard (call order, value
//! references, logging, FMU state) and nothing of hydraulics: a model plugs in through
//! [`Model`], the C ABI lives in `ffi.rs`, the only module with `unsafe` code.

pub mod ffi;
pub mod instance;
mod log_categories;
pub mod state_blob;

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
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Continuous,
    Tunable,
    Fixed,
}

/// One Real variable of the model description (generated from the declarative table).
#[derive(Clone, Copy, Debug)]
pub struct Variable {
    pub vr: u32,
    pub name: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    pub unit: &'static str,
    /// Start value (0 for calculated outputs).
    pub start: f64,
    pub min: f64,
    /// True when the limit is `value > min` rather than `value >= min`.
    pub min_exclusive: bool,
    pub max: f64,
    pub description: &'static str,
}

/// One Enumeration parameter (an FMI Integer): values 1..=items.len().
#[derive(Clone, Copy, Debug)]
pub struct EnumVariable {
    pub vr: u32,
    pub name: &'static str,
    pub type_name: &'static str,
    pub items: &'static [&'static str],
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
        let start = if v.causality == Causality::Output {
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
            e.description
        ));
    }
    s
}

/// Receives (time, description) of each mode switch, when the master wants to see them.
pub type EventSink<'a> = Option<&'a mut dyn FnMut(f64, &str)>;

/// Why a step stopped short; the model stays at its last good point, at `Model::time`.
#[derive(Debug)]
pub struct StepFailure(pub String);

/// What a model must provide to be served by this layer.
pub trait Model: Sized + Send + 'static {
    const MODEL_IDENTIFIER: &'static str;
    const INSTANTIATION_TOKEN: &'static str;
    /// Real variables, indexed by value reference.
    const VARIABLES: &'static [Variable];
    /// Enumeration parameters, indexed by (Integer) value reference.
    const ENUM_VARIABLES: &'static [EnumVariable];
    const DEFAULT_TOLERANCE: f64;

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
    /// Current model time [s].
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
    /// Appends the dynamic state (everything `initialize` does not rebuild from `reals`).
    fn save(&self, out: &mut state_blob::Writer);
    /// Restores what `save` wrote into a model freshly built by `initialize`; checks it.
    fn restore(&mut self, input: &mut state_blob::Reader) -> Result<(), String>;
}
