//! Scenario files (TOML or JSON): parameters, input signals, stop time, output interval.
//!
//! Both formats are read into one `serde_json::Value` tree and checked here, key by key, so a
//! bad file gets a sentence naming the key, the value and what is allowed. Every value is also
//! checked against the variable's own limits from the generated variable table (the same
//! check `fmi2SetReal` makes), before any simulation starts.

use serde_json::{Map, Value};

use servo_cylinder::fmi2::{Causality, EnumVariable, Model, Variable};
use servo_cylinder::model::variables;
use servo_cylinder::ExportedModel;

/// An input signal over time. Values are right-continuous: at a jump the new value holds.
#[derive(Clone, Debug, PartialEq)]
pub enum Signal {
    Constant(f64),
    /// `from` before `time`, `to` from `time` on.
    Step {
        time: f64,
        from: f64,
        to: f64,
    },
    /// `from` until `start`, linear to `to` at `end`, `to` after.
    Ramp {
        start: f64,
        end: f64,
        from: f64,
        to: f64,
    },
    /// `offset + amplitude · sin(2π · frequency · t + phase)`, phase in rad.
    Sine {
        offset: f64,
        amplitude: f64,
        frequency: f64,
        phase: f64,
    },
    /// Piecewise linear through (time, value) points, held constant outside; two points at
    /// the same time make a jump.
    Table(Vec<(f64, f64)>),
}

impl Signal {
    /// The value at `t` (the value after a jump at `t`).
    pub fn at(&self, t: f64) -> f64 {
        self.eval(t, false)
    }

    /// The value just before `t` (the value before a jump at `t`).
    pub fn before(&self, t: f64) -> f64 {
        self.eval(t, true)
    }

    fn eval(&self, t: f64, left: bool) -> f64 {
        match *self {
            Signal::Constant(v) => v,
            Signal::Step { time, from, to } => {
                if t > time || (!left && t == time) {
                    to
                } else {
                    from
                }
            }
            Signal::Ramp {
                start,
                end,
                from,
                to,
            } => {
                if t <= start {
                    from
                } else if t >= end {
                    to
                } else {
                    from + (to - from) * (t - start) / (end - start)
                }
            }
            Signal::Sine {
                offset,
                amplitude,
                frequency,
                phase,
            } => offset + amplitude * (2.0 * std::f64::consts::PI * frequency * t + phase).sin(),
            Signal::Table(ref pts) => {
                // First point at or after t (left limit) / strictly after t (right limit).
                let k = if left {
                    pts.partition_point(|p| p.0 < t)
                } else {
                    pts.partition_point(|p| p.0 <= t)
                };
                if k == 0 {
                    return pts[0].1;
                }
                if k == pts.len() {
                    return pts[k - 1].1;
                }
                let (a, b) = (pts[k - 1], pts[k]);
                if b.0 == t {
                    return b.1;
                }
                if a.0 == t {
                    return a.1;
                }
                a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0)
            }
        }
    }

    /// Times where the signal jumps or kinks: communication points are placed there.
    pub fn breakpoints(&self) -> Vec<f64> {
        match self {
            Signal::Constant(_) | Signal::Sine { .. } => vec![],
            Signal::Step { time, .. } => vec![*time],
            Signal::Ramp { start, end, .. } => vec![*start, *end],
            Signal::Table(pts) => pts.iter().map(|p| p.0).collect(),
        }
    }

    pub fn is_constant(&self) -> bool {
        matches!(self, Signal::Constant(_))
    }

    /// The values the signal takes at its extremes (to check them against the limits).
    fn extremes(&self) -> Vec<(&'static str, f64)> {
        match *self {
            Signal::Constant(v) => vec![("value", v)],
            Signal::Step { from, to, .. } | Signal::Ramp { from, to, .. } => {
                vec![("from", from), ("to", to)]
            }
            Signal::Sine {
                offset, amplitude, ..
            } => vec![
                ("offset - |amplitude|", offset - amplitude.abs()),
                ("offset + |amplitude|", offset + amplitude.abs()),
            ],
            Signal::Table(ref pts) => pts.iter().map(|p| ("a table value", p.1)).collect(),
        }
    }
}

/// One checked scenario, ready to run.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub start_time: f64,
    pub stop_time: f64,
    pub output_interval: f64,
    pub tolerance: f64,
    /// Real parameters (value reference, value), set with fmi2SetReal.
    pub reals: Vec<(u32, f64)>,
    /// Integer (enumeration) parameters, set with fmi2SetInteger.
    pub integers: Vec<(u32, i32)>,
    /// Input signals by value reference, in value-reference order.
    pub inputs: Vec<(u32, Signal)>,
}

/// A scenario shipped with the crate: name and TOML text (the files of `scenarios/`).
pub struct Shipped {
    pub name: &'static str,
    pub file: &'static str,
    pub text: &'static str,
}

pub const SHIPPED: &[Shipped] = &[
    Shipped {
        name: "open-loop-step",
        file: "open-loop-step.toml",
        text: include_str!("../../../scenarios/open-loop-step.toml"),
    },
    Shipped {
        name: "closed-loop-step",
        file: "closed-loop-step.toml",
        text: include_str!("../../../scenarios/closed-loop-step.toml"),
    },
    Shipped {
        name: "sine-tracking",
        file: "sine-tracking.toml",
        text: include_str!("../../../scenarios/sine-tracking.toml"),
    },
];

/// The DefaultExperiment of modelDescription.xml as a scenario: no parameter or input set.
pub fn default_experiment() -> Scenario {
    Scenario {
        name: "default".into(),
        description: "the DefaultExperiment of modelDescription.xml: start values only".into(),
        start_time: variables::DEFAULT_EXPERIMENT.start_time,
        stop_time: variables::DEFAULT_EXPERIMENT.stop_time,
        output_interval: variables::DEFAULT_EXPERIMENT.step_size,
        tolerance: variables::DEFAULT_TOLERANCE,
        reals: vec![],
        integers: vec![],
        inputs: vec![],
    }
}

/// Names of the shipped scenarios, `default` first.
pub fn shipped_names() -> Vec<&'static str> {
    std::iter::once("default")
        .chain(SHIPPED.iter().map(|s| s.name))
        .collect()
}

const TOP_KEYS: &[&str] = &[
    "name",
    "description",
    "start_time",
    "stop_time",
    "output_interval",
    "tolerance",
    "parameters",
    "inputs",
];

const SHAPES: &[(&str, &[&str], &[&str])] = &[
    // (shape, required fields, optional fields)
    ("constant", &["value"], &[]),
    ("step", &["time", "from", "to"], &[]),
    ("ramp", &["start", "end", "from", "to"], &[]),
    ("sine", &["offset", "amplitude", "frequency"], &["phase"]),
    ("table", &["points"], &[]),
];

/// Most rows a run may produce (about 10⁷ communication points: a 1 GB CSV).
const MAX_POINTS: f64 = 1e7;

/// Levenshtein distance, case-insensitive.
fn distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.to_lowercase().chars().collect();
    let b: Vec<char> = b.to_lowercase().chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// Up to five candidates close to `name`: a small edit distance on the whole name or on its
/// last dotted part, or one containing the other (case-insensitive), closest first.
pub fn close_names<'a>(name: &str, candidates: &[&'a str]) -> Vec<&'a str> {
    let last = |s: &str| s.rsplit('.').next().unwrap_or(s).to_lowercase();
    let (low, tail) = (name.to_lowercase(), last(name));
    let mut scored: Vec<(usize, &str)> = candidates
        .iter()
        .filter_map(|&c| {
            let lc = c.to_lowercase();
            let whole = distance(name, c);
            let part = distance(&tail, &last(c));
            let limit = (name.chars().count() / 3).max(2);
            let contains = !tail.is_empty() && tail.len() >= 2 && lc.contains(&tail)
                || lc.len() >= 2 && low.contains(&lc);
            let score = if last(c) == tail {
                0
            } else {
                whole.min(part + 1)
            };
            (whole <= limit || part <= (tail.chars().count() / 3).max(1) || contains)
                .then_some((if contains { score.min(2) } else { score }, c))
        })
        .collect();
    scored.sort();
    scored.into_iter().take(5).map(|(_, c)| c).collect()
}

fn suggest(name: &str, candidates: &[&str]) -> String {
    let close = close_names(name, candidates);
    if close.is_empty() {
        format!("no name is close; the names are: {}", candidates.join(", "))
    } else {
        format!("close names: {}", close.join(", "))
    }
}

/// "; close names: ..." or nothing (where the full list is already in the sentence).
fn hint(name: &str, candidates: &[&str]) -> String {
    let close = close_names(name, candidates);
    if close.is_empty() {
        String::new()
    } else {
        format!(" (close names: {})", close.join(", "))
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "a table/object",
    }
}

fn show(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 60 {
        format!("{}...", &s[..57])
    } else {
        s
    }
}

/// Reads scenario text into a tree; `format` is "toml" or "json" (else: JSON if the text
/// starts with `{`, TOML otherwise).
fn read_tree(text: &str, format: Option<&str>, source: &str) -> Result<Value, String> {
    let json = format.map_or(text.trim_start().starts_with('{'), |f| f == "json");
    if json {
        serde_json::from_str(text).map_err(|e| format!("{source}: not valid JSON: {e}"))
    } else {
        toml::from_str(text)
            .map_err(|e| format!("{source}: not valid TOML: {}", e.to_string().trim_end()))
    }
}

/// Reads and checks scenario text.
#[cfg(test)]
pub fn parse(text: &str, format: Option<&str>, source: &str) -> Result<Scenario, String> {
    from_tree(&read_tree(text, format, source)?, source, &[])
}

/// Checks a scenario tree; `overrides` (name, value) from the command line (`--set`) replace
/// or add parameters and constant inputs.
pub fn from_tree(
    tree: &Value,
    source: &str,
    overrides: &[(String, Value)],
) -> Result<Scenario, String> {
    // A value from the command line (--set) is named as such, not as a key of the file.
    let err = |key: &str, msg: String| {
        let name = key.split_once('.').map_or("", |(_, n)| n);
        if overrides.iter().any(|(n, _)| n == name) {
            format!("--set {name}: {msg}")
        } else {
            format!("{source}: {key}: {msg}")
        }
    };
    let Value::Object(top) = tree else {
        return Err(format!(
            "{source}: a scenario is a table/object of keys ({}), found {}",
            TOP_KEYS.join(", "),
            type_name(tree)
        ));
    };
    for k in top.keys() {
        if !TOP_KEYS.contains(&k.as_str()) {
            return Err(err(
                k,
                format!(
                    "unknown key; the keys of a scenario are {}{}",
                    TOP_KEYS.join(", "),
                    hint(k, TOP_KEYS)
                ),
            ));
        }
    }
    let string = |key: &str| -> Result<Option<String>, String> {
        match top.get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(v) => Err(err(
                key,
                format!("{} is {}; a string is expected", show(v), type_name(v)),
            )),
        }
    };
    let number = |key: &str, default: Option<f64>| -> Result<f64, String> {
        match top.get(key) {
            None => {
                default.ok_or_else(|| err(key, "missing; a number of seconds is required".into()))
            }
            Some(v) => v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                err(
                    key,
                    format!(
                        "{} is {}; a finite number is expected",
                        show(v),
                        type_name(v)
                    ),
                )
            }),
        }
    };
    let name = string("name")?.unwrap_or_else(|| {
        std::path::Path::new(source)
            .file_stem()
            .map_or("scenario".into(), |s| s.to_string_lossy().into_owned())
    });
    let description = string("description")?.unwrap_or_default();
    let start_time = number("start_time", Some(0.0))?;
    let stop_time = number("stop_time", None)?;
    if stop_time <= start_time {
        return Err(err(
            "stop_time",
            format!("{stop_time} s must be greater than start_time = {start_time} s"),
        ));
    }
    let span = stop_time - start_time;
    let output_interval = number(
        "output_interval",
        Some(variables::DEFAULT_EXPERIMENT.step_size.min(span)),
    )?;
    if !(output_interval > 0.0 && output_interval <= span) {
        return Err(err(
            "output_interval",
            format!(
                "{output_interval} s must be greater than 0 s and at most stop_time - start_time = {span} s"
            ),
        ));
    }
    if span / output_interval > MAX_POINTS {
        return Err(err(
            "output_interval",
            format!(
                "{output_interval} s gives {:.3e} communication points over {span} s; at most {MAX_POINTS:e} are allowed",
                span / output_interval
            ),
        ));
    }
    let tolerance = number("tolerance", Some(variables::DEFAULT_TOLERANCE))?;
    if !(tolerance > 0.0 && tolerance < 1.0) {
        return Err(err(
            "tolerance",
            format!("{tolerance} must lie between 0 and 1 (exclusive): it is a relative tolerance"),
        ));
    }
    let table = |key: &str| -> Result<Map<String, Value>, String> {
        match top.get(key) {
            None => Ok(Map::new()),
            Some(Value::Object(m)) => Ok(m.clone()),
            Some(v) => Err(err(
                key,
                format!(
                    "{} is {}; a table/object of variable name = value is expected",
                    show(v),
                    type_name(v)
                ),
            )),
        }
    };
    let mut params = table("parameters")?;
    let mut inputs = table("inputs")?;
    for (n, v) in overrides {
        let is_input = ExportedModel::variables()
            .iter()
            .any(|x| x.name == n && x.causality == Causality::Input);
        if is_input {
            inputs.insert(n.clone(), v.clone());
        } else {
            params.insert(n.clone(), v.clone());
        }
    }
    let mut scenario = Scenario {
        name,
        description,
        start_time,
        stop_time,
        output_interval,
        tolerance,
        reals: vec![],
        integers: vec![],
        inputs: vec![],
    };
    let all_names: Vec<&str> = ExportedModel::variables()
        .iter()
        .map(|v| v.name)
        .chain(ExportedModel::enum_variables().iter().map(|v| v.name))
        .collect();
    let param_names: Vec<&str> = ExportedModel::variables()
        .iter()
        .filter(|v| v.causality == Causality::Parameter)
        .map(|v| v.name)
        .chain(ExportedModel::enum_variables().iter().map(|v| v.name))
        .collect();
    let input_names: Vec<&str> = ExportedModel::variables()
        .iter()
        .filter(|v| v.causality == Causality::Input)
        .map(|v| v.name)
        .collect();
    for (n, v) in &params {
        let key = format!("parameters.{n}");
        if let Some(e) = ExportedModel::enum_variables().iter().find(|e| e.name == n) {
            scenario
                .integers
                .push((e.vr, enum_value(e, v).map_err(|m| err(&key, m))?));
            continue;
        }
        match ExportedModel::variables().iter().find(|x| x.name == n) {
            Some(var) if var.causality == Causality::Parameter => {
                let x = real_value(var, v).map_err(|m| err(&key, m))?;
                scenario.reals.push((var.vr, x));
            }
            Some(var) if var.causality == Causality::Input => {
                return Err(err(
                    &key,
                    format!(
                        "{} is an input, not a parameter: give it under inputs (a number holds it constant, or a signal: {})",
                        var.name,
                        shape_list()
                    ),
                ))
            }
            Some(var) => {
                return Err(err(
                    &key,
                    format!("{} is an output, calculated by the model; it cannot be set", var.name),
                ))
            }
            None => {
                let hint = if all_names.contains(&n.as_str()) {
                    String::new()
                } else {
                    format!("; {}", suggest(n, &param_names))
                };
                return Err(err(&key, format!("the FMU has no parameter named {n}{hint}")));
            }
        }
    }
    for (n, v) in &inputs {
        let key = format!("inputs.{n}");
        let Some(var) = ExportedModel::variables()
            .iter()
            .find(|x| x.name == n && x.causality == Causality::Input)
        else {
            let what = if param_names.contains(&n.as_str()) {
                format!("{n} is a parameter, not an input: give it under parameters")
            } else if all_names.contains(&n.as_str()) {
                format!("{n} is an output, calculated by the model; it cannot be driven")
            } else {
                format!(
                    "the FMU has no input named {n}; the inputs are {}{}",
                    input_names.join(", "),
                    hint(n, &input_names)
                )
            };
            return Err(err(&key, what));
        };
        let sig = signal(v).map_err(|m| err(&key, m))?;
        for (what, x) in sig.extremes() {
            var.check(x)
                .map_err(|m| err(&key, format!("{what} {x} is not allowed: {m}")))?;
        }
        scenario.inputs.push((var.vr, sig));
    }
    scenario.inputs.sort_by_key(|(vr, _)| *vr);
    scenario.reals.sort_by_key(|(vr, _)| *vr);
    scenario.integers.sort_by_key(|(vr, _)| *vr);
    Ok(scenario)
}

fn real_value(var: &Variable, v: &Value) -> Result<f64, String> {
    let x = v.as_f64().ok_or_else(|| {
        format!(
            "{} is {}; {} takes a number in {}",
            show(v),
            type_name(v),
            var.name,
            var.unit
        )
    })?;
    var.check(x)?;
    Ok(x)
}

fn enum_value(e: &EnumVariable, v: &Value) -> Result<i32, String> {
    let items: Vec<String> = e
        .items
        .iter()
        .enumerate()
        .map(|(k, n)| format!("{} = \"{n}\"", k + 1))
        .collect();
    let allowed = format!(
        "{} takes an item of {}: {}",
        e.name,
        e.type_name,
        items.join(", ")
    );
    let k = match v {
        Value::String(s) => match e.items.iter().position(|it| it == s) {
            Some(k) => k as i32 + 1,
            None => return Err(format!("\"{s}\" is not an item; {allowed}")),
        },
        // An integer, or a float with an integral value (TOML's 2.0, JSON's 2e0).
        Value::Number(n) => match n.as_f64().filter(|x| x.fract() == 0.0) {
            Some(k) if k >= 1.0 && k <= e.items.len() as f64 => k as i32,
            _ => return Err(format!("{n} is not an item; {allowed}")),
        },
        _ => return Err(format!("{} is {}; {allowed}", show(v), type_name(v))),
    };
    e.check(k)?;
    Ok(k)
}

fn shape_list() -> String {
    SHAPES
        .iter()
        .map(|(s, req, opt)| {
            let mut f: Vec<String> = req.iter().map(|x| x.to_string()).collect();
            f.extend(opt.iter().map(|x| format!("[{x}]")));
            format!("{{ shape = \"{s}\", {} }}", f.join(", "))
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// An input signal: a number (constant), an array of [time, value] points (a table), or a
/// table with a `shape`.
fn signal(v: &Value) -> Result<Signal, String> {
    match v {
        Value::Number(n) => n
            .as_f64()
            .filter(|x| x.is_finite())
            .map(Signal::Constant)
            .ok_or_else(|| format!("{n} is not a finite number")),
        Value::Array(_) => table_points(v, "the signal").map(Signal::Table),
        Value::Object(m) => {
            let shape = match m.get("shape") {
                Some(Value::String(s)) => s.as_str(),
                Some(other) => {
                    return Err(format!(
                        "shape = {} is {}; shape is one of: {}",
                        show(other),
                        type_name(other),
                        shape_list()
                    ))
                }
                None => {
                    return Err(format!(
                        "a signal table needs a shape; the shapes are: {}",
                        shape_list()
                    ))
                }
            };
            let Some(&(_, req, opt)) = SHAPES.iter().find(|s| s.0 == shape) else {
                let names: Vec<&str> = SHAPES.iter().map(|s| s.0).collect();
                return Err(format!(
                    "shape = \"{shape}\" is not a shape; the shapes are: {}{}",
                    shape_list(),
                    hint(shape, &names)
                ));
            };
            for k in m.keys() {
                if k != "shape" && !req.contains(&k.as_str()) && !opt.contains(&k.as_str()) {
                    let mut fields: Vec<&str> = req.to_vec();
                    fields.extend(opt);
                    return Err(format!(
                        "{k} is not a field of a {shape}; its fields are {}{}",
                        fields.join(", "),
                        hint(k, &fields)
                    ));
                }
            }
            for k in req {
                if !m.contains_key(*k) {
                    return Err(format!(
                        "a {shape} needs {k}; its fields are {}",
                        req.join(", ")
                    ));
                }
            }
            let num = |k: &str| -> Result<f64, String> {
                match m.get(k) {
                    None => Ok(0.0),
                    Some(v) => v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                        format!(
                            "{k} = {} is {}; a finite number is expected",
                            show(v),
                            type_name(v)
                        )
                    }),
                }
            };
            Ok(match shape {
                "constant" => Signal::Constant(num("value")?),
                "step" => Signal::Step {
                    time: num("time")?,
                    from: num("from")?,
                    to: num("to")?,
                },
                "ramp" => {
                    let (start, end) = (num("start")?, num("end")?);
                    if end <= start {
                        return Err(format!(
                            "end = {end} s must be later than start = {start} s"
                        ));
                    }
                    Signal::Ramp {
                        start,
                        end,
                        from: num("from")?,
                        to: num("to")?,
                    }
                }
                "sine" => {
                    let frequency = num("frequency")?;
                    if frequency < 0.0 {
                        return Err(format!(
                            "frequency = {frequency} Hz must not be negative"
                        ));
                    }
                    Signal::Sine {
                        offset: num("offset")?,
                        amplitude: num("amplitude")?,
                        frequency,
                        phase: num("phase")?,
                    }
                }
                _ => Signal::Table(table_points(&m["points"], "points")?),
            })
        }
        other => Err(format!(
            "{} is {}; a signal is a number (constant), an array of [time, value] points, or one of: {}",
            show(other),
            type_name(other),
            shape_list()
        )),
    }
}

fn table_points(v: &Value, what: &str) -> Result<Vec<(f64, f64)>, String> {
    let Value::Array(items) = v else {
        return Err(format!(
            "{what} = {} is {}; an array of [time, value] pairs is expected",
            show(v),
            type_name(v)
        ));
    };
    if items.is_empty() {
        return Err(format!(
            "{what} is empty; give at least one [time, value] pair"
        ));
    }
    let mut pts: Vec<(f64, f64)> = Vec::with_capacity(items.len());
    for (i, p) in items.iter().enumerate() {
        let pair = p.as_array().filter(|a| a.len() == 2).and_then(|a| {
            let (t, x) = (a[0].as_f64()?, a[1].as_f64()?);
            (t.is_finite() && x.is_finite()).then_some((t, x))
        });
        let Some((t, x)) = pair else {
            return Err(format!(
                "{what}[{i}] = {} is not a [time, value] pair of finite numbers",
                show(p)
            ));
        };
        if let Some(&(t_prev, _)) = pts.last() {
            if t < t_prev {
                return Err(format!(
                    "{what}[{i}]: time {t} s comes before the previous point's {t_prev} s; times must not decrease"
                ));
            }
            if pts.len() >= 2 && pts[pts.len() - 2].0 == t {
                return Err(format!(
                    "{what}[{i}]: a third point at {t} s; a jump takes exactly two points at one time"
                ));
            }
        }
        pts.push((t, x));
    }
    Ok(pts)
}

/// Looks a scenario up: a shipped name (`default` included; case, spaces and underscores do
/// not matter), or a path to a .toml / .json file.
pub fn load(arg: &str, overrides: &[(String, Value)]) -> Result<Scenario, String> {
    let path = std::path::Path::new(arg);
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if path.is_file() || matches!(ext.as_deref(), Some("toml" | "json")) {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {arg}: {e}"))?;
        let format = match ext.as_deref() {
            Some("json") => Some("json"),
            Some("toml") => Some("toml"),
            _ => None,
        };
        let tree = read_tree(&text, format, arg)?;
        return from_tree(&tree, arg, overrides);
    }
    let key = arg.trim().to_lowercase().replace([' ', '_'], "-");
    if key == "default" {
        if overrides.is_empty() {
            return Ok(default_experiment());
        }
        let d = default_experiment();
        let tree = serde_json::json!({
            "name": "default",
            "description": d.description,
            "stop_time": d.stop_time,
            "output_interval": d.output_interval,
            "tolerance": d.tolerance,
        });
        return from_tree(&tree, "default", overrides);
    }
    match SHIPPED.iter().find(|s| s.name == key) {
        Some(s) => {
            let tree: Value = toml::from_str(s.text)
                .map_err(|e| format!("shipped scenario {} is broken: {e}", s.file))?;
            from_tree(&tree, &format!("scenarios/{}", s.file), overrides)
        }
        None => {
            let names = shipped_names();
            Err(format!(
                "no scenario named {arg} and no such file; the shipped scenarios are {} ({}); a scenario file ends in .toml or .json",
                names.join(", "),
                suggest(&key, &names)
            ))
        }
    }
}

/// Parses `--set NAME=VALUE`: VALUE as JSON (a number, or a string such as an item name).
pub fn parse_override(arg: &str) -> Result<(String, Value), String> {
    let (n, v) = arg
        .split_once('=')
        .ok_or_else(|| format!("--set {arg}: expected NAME=VALUE, e.g. --set load.m=200"))?;
    let v = v.trim();
    let value = serde_json::from_str(v).unwrap_or_else(|_| Value::String(v.to_string()));
    Ok((n.trim().to_string(), value))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toml_err(text: &str) -> String {
        parse(text, Some("toml"), "t.toml").unwrap_err()
    }

    #[test]
    fn shipped_scenarios_parse_and_match_the_files() {
        for s in SHIPPED {
            let on_disk = std::fs::read_to_string(format!(
                "{}/scenarios/{}",
                env!("CARGO_MANIFEST_DIR"),
                s.file
            ))
            .unwrap();
            assert_eq!(on_disk, s.text, "{}", s.file);
            let sc = load(s.name, &[]).unwrap();
            assert_eq!(sc.name, s.name);
        }
        let files = std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios"))
            .unwrap()
            .count();
        assert_eq!(files, SHIPPED.len(), "every file of scenarios/ is shipped");
    }

    #[test]
    fn closed_loop_step_sets_integers_and_reals() {
        let s = load("closed loop step", &[]).unwrap();
        assert_eq!(s.integers.len(), 2);
        let e = ExportedModel::enum_variables();
        let mode = e.iter().find(|v| v.name == "control.mode").unwrap();
        let supply = e.iter().find(|v| v.name == "supply.model").unwrap();
        assert!(s.integers.contains(&(mode.vr, 3)));
        assert!(s.integers.contains(&(supply.vr, 2)));
        let y_ref = ExportedModel::variables()
            .iter()
            .find(|v| v.name == "y_ref")
            .unwrap();
        let (_, sig) = s.inputs.iter().find(|(vr, _)| *vr == y_ref.vr).unwrap();
        assert_eq!(sig.at(0.999), 0.2);
        assert_eq!(sig.at(1.0), 0.7);
        assert_eq!(sig.before(1.0), 0.2);
        assert_eq!(s.stop_time, 3.0);
    }

    #[test]
    fn signals_evaluate_as_documented() {
        let t = Signal::Table(vec![(0.0, 0.0), (1.0, 1.0), (1.0, 3.0), (2.0, 1.0)]);
        assert_eq!(t.at(-1.0), 0.0);
        assert_eq!(t.at(0.5), 0.5);
        assert_eq!(t.before(1.0), 1.0);
        assert_eq!(t.at(1.0), 3.0);
        assert_eq!(t.at(1.5), 2.0);
        assert_eq!(t.at(9.0), 1.0);
        let r = Signal::Ramp {
            start: 1.0,
            end: 3.0,
            from: 2.0,
            to: 4.0,
        };
        assert_eq!((r.at(0.0), r.at(2.0), r.at(5.0)), (2.0, 3.0, 4.0));
        let s = Signal::Sine {
            offset: 0.15,
            amplitude: 0.05,
            frequency: 1.0,
            phase: 0.0,
        };
        assert!((s.at(0.25) - 0.2).abs() < 1e-15);
        assert_eq!(r.breakpoints(), vec![1.0, 3.0]);
    }

    #[test]
    fn bad_files_name_the_key_the_value_and_what_is_allowed() {
        let e = toml_err("stop_time = 1\n[parameters]\n\"friction.Fc\" = 3\n");
        assert!(
            e.contains("parameters.friction.Fc") && e.contains("friction.F_c"),
            "{e}"
        );
        let e = toml_err("stop_time = 1\n[parameters]\n\"load.m\" = -1\n");
        assert!(
            e.contains("load.m = -1 kg is below its minimum 0.001 kg"),
            "{e}"
        );
        let e = toml_err("stop_time = 1\n[parameters]\n\"control.mode\" = \"pid\"\n");
        assert!(
            e.contains("\"pid\" is not an item") && e.contains("2 = \"pid_feedforward\""),
            "{e}"
        );
        let e = toml_err("stop_time = 1\n[parameters]\n\"control.mode\" = 4\n");
        assert!(e.contains("4 is not an item"), "{e}");
        let e = toml_err("stop_time = 1\n[parameters]\n\"control.mode\" = 2.5\n");
        assert!(e.contains("2.5 is not an item"), "{e}");
        let ok = parse(
            "stop_time = 1\n[parameters]\n\"control.mode\" = 2.0\n",
            None,
            "t",
        );
        assert_eq!(ok.unwrap().integers[0].1, 2);
        let e = toml_err("stop_time = 1\n[inputs]\nu = { shape = \"square\" }\n");
        assert!(
            e.contains("inputs.u") && e.contains("\"square\" is not a shape") && e.contains("sine"),
            "{e}"
        );
        let e = toml_err("stop_time = 1\n[inputs]\nu = { shape = \"sine\", offset = 0, amplitude = 2, frequency = 1 }\n");
        assert!(
            e.contains("offset - |amplitude| -2 is not allowed")
                && e.contains("below its minimum -1"),
            "{e}"
        );
        let e = toml_err(
            "stop_time = 1\n[inputs]\nu = { shape = \"step\", time = 1, from = 0, too = 1 }\n",
        );
        assert!(
            e.contains("too is not a field of a step") && e.contains("close names: to"),
            "{e}"
        );
        let e = toml_err("stop_time = 1\n[inputs]\n\"load.m\" = 3\n");
        assert!(e.contains("load.m is a parameter, not an input"), "{e}");
        let e = toml_err("stop_time = 1\n[parameters]\nF_ext = 3\n");
        assert!(e.contains("F_ext is an input, not a parameter"), "{e}");
        let e = toml_err("stop_time = 1\n[parameters]\ny = 3\n");
        assert!(
            e.contains("the FMU has no parameter named y") || e.contains("output"),
            "{e}"
        );
        let e = toml_err("stoptime = 1\n");
        assert!(
            e.contains("stoptime: unknown key") && e.contains("stop_time"),
            "{e}"
        );
        let e = toml_err("description = \"x\"\n");
        assert!(e.contains("stop_time: missing"), "{e}");
        let e = toml_err("stop_time = 1\noutput_interval = 0\n");
        assert!(
            e.contains("output_interval: 0 s must be greater than 0 s"),
            "{e}"
        );
        let e = toml_err("stop_time = 1\n[inputs]\nu = [[0, 0], [1]]\n");
        assert!(e.contains("[1] = [1] is not a [time, value] pair"), "{e}");
        let e = toml_err("stop_time = 1\n[inputs]\nu = [[1, 0], [0.5, 1]]\n");
        assert!(e.contains("times must not decrease"), "{e}");
        let e = toml_err("stop_time = = 1\n");
        assert!(e.contains("not valid TOML") && e.contains("line 1"), "{e}");
        let e = parse("{\"stop_time\": 1,}", Some("json"), "t.json").unwrap_err();
        assert!(e.contains("not valid JSON") && e.contains("line 1"), "{e}");
    }

    #[test]
    fn close_names_find_typos_and_missing_prefixes() {
        let names: Vec<&str> = ExportedModel::variables().iter().map(|v| v.name).collect();
        assert_eq!(close_names("F_c", &names)[0], "friction.F_c");
        assert_eq!(close_names("valve.xmax", &names)[0], "valve.x_max");
        assert_eq!(close_names("load.mass", &names)[0], "load.m");
        assert!(close_names("zzzzzzzz", &names).is_empty());
    }

    #[test]
    fn a_bad_override_is_named_as_such() {
        let e = load("open-loop-step", &[parse_override("load.mass=3").unwrap()]).unwrap_err();
        assert!(
            e.starts_with(
                "--set load.mass: the FMU has no parameter named load.mass; close names: load.m"
            ),
            "{e}"
        );
    }

    #[test]
    fn overrides_replace_parameters_and_inputs() {
        let set = [
            parse_override("load.m=200").unwrap(),
            parse_override("F_ext=0").unwrap(),
            parse_override("control.mode=pi_spool").unwrap(),
        ];
        let s = load("open-loop-step", &set).unwrap();
        assert!(s.reals.iter().any(|&(_, v)| v == 200.0));
        let mode = ExportedModel::enum_variables()
            .iter()
            .find(|e| e.name == "control.mode")
            .unwrap();
        assert_eq!(s.integers, vec![(mode.vr, 3)]);
        assert!(s.inputs.iter().any(|(_, s)| *s == Signal::Constant(0.0)));
    }
}
