//! `rust-master FMU OUT.csv [options]`: a fixed-grid FMI 2.0 co-simulation master on rust-fmi's
//! importer, writing every Real output at every communication point.
//!
//! The call sequence is the one fmpy's `simulate_fmu` makes for an FMI 2.0 co-simulation FMU
//! (so that the two runs can be compared bit for bit, tests/python/test_rust_master.py):
//! fmi2Instantiate (not visible, logging off), fmi2SetupExperiment (tolerance, start and stop
//! time), one fmi2SetReal / fmi2SetInteger per start value in model-description order,
//! fmi2EnterInitializationMode, the inputs at the start time, fmi2ExitInitializationMode; then
//! fmi2GetReal of every Real output, and at each communication point t_k: the inputs at t_k
//! (one fmi2SetReal), fmi2DoStep(t_k, t_{k+1} − t_k, true), fmi2GetReal of the outputs, until
//! t_k reaches the stop time; fmi2Terminate, fmi2FreeInstance. Start values are all set
//! before fmi2EnterInitializationMode: fmpy does so for inputs and for variables with
//! initial = exact or approx, which are all the ones this FMU lets a master set.
//!
//! Options (defaults from the model description's DefaultExperiment):
//!   --stop-time T        s
//!   --step H             the communication step, s
//!   --tolerance TOL      relative tolerance passed to fmi2SetupExperiment, or `none`
//!   --set NAME=VALUE     a start value (Real or Integer variable by name); repeatable
//!   --input NAME=TABLE   an input signal, TABLE = t0:v0,t1:v1,...: linear between points, held
//!                        outside them, the later value at a jump (two points at one time)
//!   --interpolation fmpy|linear
//!                        between points w0·v0 + w1·v1 as fmpy (the default), or
//!                        v0 + (v1 − v0)·s: the same value up to its last bit

use std::fmt::Write as _;
use std::process::ExitCode;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::schema::fmi2::{Causality, ScalarVariableElement};
use fmi::traits::FmiImport;

#[derive(Clone, Copy)]
enum Kind {
    Real,
    Integer,
}

struct Variable {
    /// Position in the model description: fmpy sets start values and inputs in this order.
    index: usize,
    vr: u32,
    kind: Kind,
}

/// A piecewise-linear signal through (time, value) points with non-decreasing times.
struct Table {
    index: usize,
    vr: u32,
    points: Vec<(f64, f64)>,
}

/// Python's `math.isclose` with its defaults (relative 1e-9, no absolute tolerance): the test
/// fmpy's loop and input interpolation use for times.
fn isclose(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

impl Table {
    /// The value at `t`, in fmpy's arithmetic (`fmpy.simulation.Input.interpolate` for a
    /// continuous input): held before the first and after the last point; at a jump (two
    /// points at one time, within `isclose`) the value before it, or with `after_event` the
    /// value after it; between points w0·v0 + w1·v1 with w0 = (t1 − t)/(t1 − t0), w1 = 1 − w0.
    /// On a sloped segment that form and v0 + (v1 − v0)·(t − t0)/(t1 − t0) (`linear`) differ
    /// in the last bit at about half the points, so only the first sets fmpy's input bits.
    fn at(&self, t: f64, after_event: bool, linear: bool) -> f64 {
        let p = &self.points;
        if p.len() < 2 {
            return p[0].1;
        }
        // numpy.searchsorted(times, t), side "left": the first point not before t.
        let mut i = p.partition_point(|&(ti, _)| ti < t);
        if i == 0 {
            return p[0].1;
        }
        if i == p.len() {
            return p[p.len() - 1].1;
        }
        if isclose(t, p[i].0) && i < p.len() - 1 && isclose(p[i].0, p[i + 1].0) {
            if after_event {
                while i < p.len() - 1 && isclose(p[i].0, p[i + 1].0) {
                    i += 1;
                }
            }
            return p[i].1;
        }
        let ((t0, v0), (t1, v1)) = (p[i - 1], p[i]);
        if linear {
            return v0 + (v1 - v0) * (t - t0) / (t1 - t0);
        }
        let w0 = (t1 - t) / (t1 - t0);
        let w1 = 1.0 - w0;
        w0 * v0 + w1 * v1
    }
}

struct Args {
    fmu: String,
    out: String,
    stop_time: Option<f64>,
    step: Option<f64>,
    tolerance: Option<Option<f64>>,
    sets: Vec<(String, String)>,
    inputs: Vec<(String, String)>,
    linear: bool,
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let mut pos = Vec::new();
    let mut a = Args {
        fmu: String::new(),
        out: String::new(),
        stop_time: None,
        step: None,
        tolerance: None,
        sets: Vec::new(),
        inputs: Vec::new(),
        linear: false,
    };
    let number = |flag: &str, v: Option<String>| -> Result<f64, String> {
        let v = v.ok_or(format!("{flag} needs a value"))?;
        v.parse().map_err(|_| format!("{flag} {v}: not a number"))
    };
    let pair = |flag: &str, v: Option<String>| -> Result<(String, String), String> {
        let v = v.ok_or(format!("{flag} needs NAME=VALUE"))?;
        let (n, x) = v
            .split_once('=')
            .ok_or(format!("{flag} {v}: expected NAME=VALUE"))?;
        Ok((n.to_string(), x.to_string()))
    };
    while let Some(arg) = it.next() {
        match arg.as_str() {
            "--stop-time" => a.stop_time = Some(number("--stop-time", it.next())?),
            "--step" => a.step = Some(number("--step", it.next())?),
            "--tolerance" => {
                let v = it.next();
                a.tolerance = Some(match v.as_deref() {
                    Some("none") => None,
                    _ => Some(number("--tolerance", v)?),
                });
            }
            "--set" => a.sets.push(pair("--set", it.next())?),
            "--input" => a.inputs.push(pair("--input", it.next())?),
            "--interpolation" => {
                a.linear = match it.next().as_deref() {
                    Some("fmpy") => false,
                    Some("linear") => true,
                    v => return Err(format!("--interpolation {v:?}: expected fmpy or linear")),
                }
            }
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            _ => pos.push(arg),
        }
    }
    let [fmu, out] = <[String; 2]>::try_from(pos)
        .map_err(|_| "usage: rust-master FMU OUT.csv [--stop-time T] [--step H] [--tolerance TOL|none] [--set NAME=VALUE]... [--input NAME=t0:v0,t1:v1,...]... [--interpolation fmpy|linear]".to_string())?;
    a.fmu = fmu;
    a.out = out;
    Ok(a)
}

fn check(what: &str, r: Result<fmi::fmi2::Fmi2Res, fmi::fmi2::Fmi2Error>) -> Result<(), String> {
    r.map(|_| ()).map_err(|e| format!("{what}: {e}"))
}

fn run(a: Args) -> Result<(), String> {
    let import: Fmi2Import =
        fmi::import::from_path(&a.fmu).map_err(|e| format!("{}: {e}", a.fmu))?;
    let md = import.model_description();
    let de = md.default_experiment.clone().unwrap_or_default();
    let t0 = de.start_time();
    let stop = a.stop_time.unwrap_or(de.stop_time());
    let h = a
        .step
        .or(de.step_size())
        .ok_or("no --step and no DefaultExperiment stepSize")?;
    let tolerance = a.tolerance.unwrap_or(de.tolerance);
    if !(h > 0.0 && stop >= t0) {
        return Err(format!(
            "step {h} s must be > 0 and stop time {stop} s >= start {t0} s"
        ));
    }

    let lookup = |name: &str| -> Result<Variable, String> {
        let (index, v) = md
            .get_model_variables()
            .enumerate()
            .find(|(_, v)| v.name == name)
            .ok_or(format!("no variable {name} in the model description"))?;
        let kind = match v.elem {
            ScalarVariableElement::Real(_) => Kind::Real,
            ScalarVariableElement::Integer(_) | ScalarVariableElement::Enumeration => Kind::Integer,
            _ => {
                return Err(format!(
                    "{name}: only Real and Integer variables are supported"
                ))
            }
        };
        Ok(Variable {
            index,
            vr: v.value_reference,
            kind,
        })
    };
    let mut sets = Vec::new();
    for (name, value) in &a.sets {
        let v = lookup(name)?;
        let bad = || format!("--set {name}={value}: not a number of the variable's type");
        let x = match v.kind {
            Kind::Real => value.parse::<f64>().map_err(|_| bad())?,
            Kind::Integer => value.parse::<i32>().map_err(|_| bad())? as f64,
        };
        sets.push((v, x));
    }
    let mut inputs = Vec::new();
    for (name, table) in &a.inputs {
        let v = lookup(name)?;
        if !matches!(v.kind, Kind::Real) {
            return Err(format!("--input {name}: only Real inputs are supported"));
        }
        let mut points = Vec::new();
        for p in table.split(',') {
            let (t, x) = p
                .split_once(':')
                .ok_or(format!("--input {name}: point {p} is not t:v"))?;
            let num = |s: &str| {
                s.parse::<f64>()
                    .map_err(|_| format!("--input {name}: {s} is not a number"))
            };
            points.push((num(t)?, num(x)?));
        }
        if points.windows(2).any(|w| w[1].0 < w[0].0) {
            return Err(format!("--input {name}: the times decrease"));
        }
        inputs.push(Table {
            index: v.index,
            vr: v.vr,
            points,
        });
    }
    sets.sort_by_key(|(v, _)| v.index);
    inputs.sort_by_key(|s| s.index);
    let input_vrs: Vec<u32> = inputs.iter().map(|s| s.vr).collect();
    let outputs: Vec<(&str, u32)> = md
        .get_model_variables()
        .filter(|v| {
            v.causality == Causality::Output && matches!(v.elem, ScalarVariableElement::Real(_))
        })
        .map(|v| (v.name.as_str(), v.value_reference))
        .collect();
    let out_vrs: Vec<u32> = outputs.iter().map(|o| o.1).collect();

    let mut inst: InstanceCS = import
        .instantiate_cs("rust-master", false, false)
        .map_err(|e| format!("fmi2Instantiate: {e}"))?;
    check(
        "fmi2SetupExperiment",
        inst.setup_experiment(tolerance, t0, Some(stop)),
    )?;
    for (v, x) in &sets {
        match v.kind {
            Kind::Real => check("fmi2SetReal", inst.set_real(&[v.vr], &[*x]))?,
            Kind::Integer => check("fmi2SetInteger", inst.set_integer(&[v.vr], &[*x as i32]))?,
        }
    }
    check(
        "fmi2EnterInitializationMode",
        Common::enter_initialization_mode(&mut inst),
    )?;
    // fmpy sets all continuous inputs in one fmi2SetReal call, and none if it has no signals.
    let apply = |inst: &mut InstanceCS, t: f64, after_event: bool| -> Result<(), String> {
        if inputs.is_empty() {
            return Ok(());
        }
        let values: Vec<f64> = inputs
            .iter()
            .map(|s| s.at(t, after_event, a.linear))
            .collect();
        check("fmi2SetReal (inputs)", inst.set_real(&input_vrs, &values))
    };
    apply(&mut inst, t0, false)?;
    check(
        "fmi2ExitInitializationMode",
        Common::exit_initialization_mode(&mut inst),
    )?;

    let mut csv = String::from("time");
    for (name, _) in &outputs {
        write!(csv, ",{name}").unwrap();
    }
    csv.push('\n');
    let mut y = vec![0.0; out_vrs.len()];
    let mut record = |inst: &mut InstanceCS, t: f64| -> Result<(), String> {
        check("fmi2GetReal", inst.get_real(&out_vrs, &mut y))?;
        // `{:e}` prints the shortest digits that read back to the same f64.
        write!(csv, "{t:e}").unwrap();
        for x in &y {
            write!(csv, ",{x:e}").unwrap();
        }
        csv.push('\n');
        Ok(())
    };
    // fmpy's time arithmetic: t_{k+1} = t_0 + (k + 1)·h and the step t_{k+1} − t_k (not h
    // itself: the two differ in the last bits), the end once t_k reaches the stop time.
    let mut t = t0;
    record(&mut inst, t)?;
    let mut k: u64 = 0;
    let events: Vec<f64> = inputs
        .iter()
        .flat_map(|s| {
            s.points
                .windows(2)
                .filter(|w| w[0].0 == w[1].0)
                .map(|w| w[0].0)
        })
        .collect();
    while !(t > stop || isclose(t, stop)) {
        let regular = t0 + (k + 1) as f64 * h;
        let mut t_next = regular;
        // canHandleVariableCommunicationStepSize: fmpy ends a step at an input jump between
        // grid points, and makes a last, shorter step to a stop time off the grid.
        let event = events
            .iter()
            .copied()
            .filter(|&e| e > t && !isclose(e, t))
            .fold(f64::INFINITY, f64::min);
        if t_next > event && !isclose(t_next, event) {
            t_next = event;
        }
        if t_next > stop && !isclose(t_next, stop) {
            t_next = stop;
        }
        apply(&mut inst, t, true)?;
        check("fmi2DoStep", inst.do_step(t, t_next - t, true))?;
        t = t_next;
        record(&mut inst, t)?;
        if isclose(t, regular) {
            k += 1;
        }
    }
    check("fmi2Terminate", Common::terminate(&mut inst))?;
    drop(inst);
    std::fs::write(&a.out, csv).map_err(|e| format!("{}: {e}", a.out))
}

fn main() -> ExitCode {
    match parse_args().and_then(run) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rust-master: {e}");
            ExitCode::FAILURE
        }
    }
}
