//! Runs a scenario through the generic FMI instance (the code the C ABI drives): instantiate,
//! set up the experiment, set the Integer and Real parameters and the inputs' initial values,
//! initialize, then step from communication point to communication point, setting each input
//! and its first derivative (fmi2SetRealInputDerivatives) before every step.

use std::io::{IsTerminal, Write};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use servo_cylinder::fmi2::instance::{is_close, Instance};
use servo_cylinder::fmi2::{Causality, Interface, Model, Status};
use servo_cylinder::solver::Stats;
use servo_cylinder::ExportedModel;

use crate::scenario::Scenario;

/// One column of the results: a variable name and its unit.
#[derive(Clone, Debug)]
pub struct Column {
    pub name: &'static str,
    pub unit: &'static str,
}

/// The results of a run, one row per communication point.
pub struct Results {
    /// `time`, the driven inputs, then every output (value-reference order).
    pub columns: Vec<Column>,
    pub rows: Vec<Vec<f64>>,
    pub stats: Stats,
    pub wall: Duration,
    /// Why the run stopped early, if it did (the rows hold what was computed until then).
    pub failure: Option<String>,
}

impl Results {
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.columns.iter().position(|c| c.name == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }

    /// The CSV text: a header `time,name [unit],...`, values in shortest round-trip form.
    pub fn csv(&self) -> String {
        let mut out = String::with_capacity(self.rows.len() * self.columns.len() * 14);
        for (i, c) in self.columns.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            if c.name == "time" {
                out.push_str("time");
            } else {
                out.push_str(&format!("{} [{}]", c.name, c.unit));
            }
        }
        out.push('\n');
        for r in &self.rows {
            out.push_str(&format!("{}", r[0]));
            for v in &r[1..] {
                out.push_str(&format!(",{v:e}"));
            }
            out.push('\n');
        }
        out
    }
}

/// The communication points: the uniform grid `start + k · interval` (a shorter last step if
/// the span is not a multiple), plus every breakpoint of the input signals (jumps, kinks) that
/// is not already on it. Each point carries the time at which the signals are evaluated: the
/// breakpoint itself where one coincides with a grid point to 1e-9 (relative).
pub fn schedule(s: &Scenario) -> Vec<(f64, f64)> {
    let (t0, t1, h) = (s.start_time, s.stop_time, s.output_interval);
    let n = ((t1 - t0) / h * (1.0 + 1e-12)).floor() as usize;
    let mut pts: Vec<(f64, f64)> = (0..=n).map(|k| t0 + k as f64 * h).map(|t| (t, t)).collect();
    if !is_close(pts[n].0, t1) {
        pts.push((t1, t1));
    } else {
        pts[n] = (t1, t1);
    }
    let mut extra = vec![];
    for (_, sig) in &s.inputs {
        for b in sig.breakpoints() {
            if !(b > t0 && b < t1) {
                continue;
            }
            let k = pts.partition_point(|p| p.0 < b);
            let near = [k.wrapping_sub(1), k]
                .into_iter()
                .filter_map(|i| pts.get(i).map(|p| (i, p.0)))
                .find(|&(_, t)| is_close(t, b));
            match near {
                Some((i, _)) => pts[i].1 = b,
                None => extra.push((b, b)),
            }
        }
    }
    pts.extend(extra);
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts.dedup_by(|a, b| is_close(a.0, b.0));
    pts
}

/// Progress on stderr for runs longer than a second (`SERVO_FMU_PROGRESS_AFTER` seconds): a
/// line rewritten in place on a terminal, a line every 10 % otherwise. Silent when disabled.
struct Progress {
    enabled: bool,
    after: Duration,
    tty: bool,
    start: Instant,
    last: Instant,
    last_decile: i64,
    printed: bool,
    label: String,
}

impl Progress {
    fn new(enabled: bool, label: &str) -> Self {
        let now = Instant::now();
        let after = std::env::var("SERVO_FMU_PROGRESS_AFTER")
            .ok()
            .and_then(|v| v.parse::<f64>().ok())
            .filter(|v| v.is_finite() && *v >= 0.0)
            .unwrap_or(1.0);
        Progress {
            enabled,
            after: Duration::from_secs_f64(after),
            tty: std::io::stderr().is_terminal(),
            start: now,
            last: now,
            last_decile: 0,
            printed: false,
            label: label.to_string(),
        }
    }

    fn update(&mut self, t: f64, t0: f64, t1: f64) {
        if !self.enabled {
            return;
        }
        let now = Instant::now();
        let elapsed = now - self.start;
        if elapsed < self.after {
            return;
        }
        let frac = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let decile = (frac * 10.0).floor() as i64;
        let due = if self.tty {
            now - self.last >= Duration::from_millis(200)
        } else {
            decile > self.last_decile
        };
        if !due {
            return;
        }
        self.last = now;
        self.last_decile = decile;
        let left = if frac > 0.0 {
            format!(
                ", ~{:.1} s left",
                elapsed.as_secs_f64() * (1.0 - frac) / frac
            )
        } else {
            String::new()
        };
        let line = format!(
            "{}: {:3.0} % (t = {t:.3} s of {t1} s), {:.1} s{left}",
            self.label,
            frac * 100.0,
            elapsed.as_secs_f64()
        );
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = write!(err, "\r{line:<78}");
        } else {
            let _ = writeln!(err, "{line}");
        }
        let _ = err.flush();
        self.printed = true;
    }

    fn finish(&mut self) {
        if self.enabled && self.printed && self.tty {
            eprintln!();
        }
    }
}

fn check(what: &str, s: Status, log: &Mutex<Vec<String>>) -> Result<(), String> {
    if s <= Status::Warning {
        return Ok(());
    }
    let last = log.lock().map(|l| l.last().cloned()).unwrap_or(None);
    Err(match last {
        Some(m) => format!("{what} returned {s:?}: {m}"),
        None => format!("{what} returned {s:?}"),
    })
}

/// Runs the scenario; `progress` enables the progress indication.
pub fn run(s: &Scenario, progress: bool) -> Result<Results, String> {
    let log: Arc<Mutex<Vec<String>>> = Arc::default();
    let sink_log = Arc::clone(&log);
    // Warnings and informational lines go to stderr at once; errors end up in the Err.
    let sink = Box::new(move |st: Status, cat: &str, msg: &str| {
        if st > Status::Warning {
            if let Ok(mut l) = sink_log.lock() {
                l.push(msg.to_string());
            }
        } else {
            eprintln!("[{st:?}] {cat}: {msg}");
        }
    });
    let mut inst = Instance::<ExportedModel>::new(
        Interface::CoSimulation,
        ExportedModel::INSTANTIATION_TOKEN.as_str(),
        None,
        Some(sink),
        false,
    )
    .map_err(|(_, e)| e)?;
    let (t0, t1) = (s.start_time, s.stop_time);
    check(
        "fmi2SetupExperiment",
        inst.setup_experiment(Some(s.tolerance), t0, Some(t1)),
        &log,
    )?;
    // Integer (enumeration) parameters first, then Reals, then the inputs' initial values.
    let (ivr, ival): (Vec<u32>, Vec<i32>) = s.integers.iter().copied().unzip();
    check("fmi2SetInteger", inst.set_integer(&ivr, &ival), &log)?;
    let (rvr, rval): (Vec<u32>, Vec<f64>) = s.reals.iter().copied().unzip();
    check("fmi2SetReal (parameters)", inst.set_real(&rvr, &rval), &log)?;
    let in_vrs: Vec<u32> = s.inputs.iter().map(|(vr, _)| *vr).collect();
    let first: Vec<f64> = s.inputs.iter().map(|(_, sig)| sig.at(t0)).collect();
    check("fmi2SetReal (inputs)", inst.set_real(&in_vrs, &first), &log)?;
    check(
        "fmi2EnterInitializationMode",
        inst.enter_initialization_mode(),
        &log,
    )?;
    check(
        "fmi2ExitInitializationMode",
        inst.exit_initialization_mode(),
        &log,
    )
    .map_err(|e| format!("the FMU refused the scenario at initialization: {e}"))?;

    let vars = &ExportedModel::variables();
    let outs: Vec<_> = vars
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    let out_vrs: Vec<u32> = outs.iter().map(|v| v.vr).collect();
    let mut columns = vec![Column {
        name: "time",
        unit: "s",
    }];
    columns.extend(s.inputs.iter().map(|(vr, _)| {
        let v = &vars[*vr as usize];
        Column {
            name: v.name,
            unit: v.unit,
        }
    }));
    columns.extend(outs.iter().map(|v| Column {
        name: v.name,
        unit: v.unit,
    }));

    let pts = schedule(s);
    let moving: Vec<usize> = (0..s.inputs.len())
        .filter(|&i| !s.inputs[i].1.is_constant())
        .collect();
    let mv_vrs: Vec<u32> = moving.iter().map(|&i| in_vrs[i]).collect();
    let orders = vec![1; moving.len()];
    let mut vals = vec![0.0; out_vrs.len()];
    let mut rows = Vec::with_capacity(pts.len());
    let mut prog = Progress::new(progress, &s.name);
    let wall = Instant::now();
    let mut failure = None;
    for k in 0..pts.len() {
        let (t, te) = pts[k];
        check("fmi2GetReal", inst.get_real(&out_vrs, &mut vals), &log)?;
        let mut row = Vec::with_capacity(columns.len());
        row.push(t);
        row.extend(s.inputs.iter().map(|(_, sig)| sig.at(te)));
        row.extend_from_slice(&vals);
        rows.push(row);
        let Some(&(t_next, te_next)) = pts.get(k + 1) else {
            break;
        };
        let h = t_next - t;
        if !moving.is_empty() {
            // The value from this point on and the slope that reaches the next point's value
            // from before it (the FMU moves the input linearly within the step).
            let now: Vec<f64> = moving.iter().map(|&i| s.inputs[i].1.at(te)).collect();
            let rates: Vec<f64> = moving
                .iter()
                .zip(&now)
                .map(|(&i, x)| (s.inputs[i].1.before(te_next) - x) / (te_next - te))
                .collect();
            check("fmi2SetReal (inputs)", inst.set_real(&mv_vrs, &now), &log)?;
            check(
                "fmi2SetRealInputDerivatives",
                inst.set_input_derivatives(&mv_vrs, &orders, &rates),
                &log,
            )?;
        }
        let st = inst.do_step(t, h);
        if st != Status::Ok {
            let reached = inst.last_successful_time();
            let why = check("fmi2DoStep", st, &log).err().unwrap_or_default();
            failure = Some(format!(
                "the run stopped at t = {reached} s of {t1} s: {why}"
            ));
            break;
        }
        prog.update(t_next, t0, t1);
    }
    prog.finish();
    let wall = wall.elapsed();
    let stats = inst.model().map(|m| m.stats()).unwrap_or_default();
    if failure.is_none() {
        check("fmi2Terminate", inst.terminate(), &log)?;
    }
    Ok(Results {
        columns,
        rows,
        stats,
        wall,
        failure,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{default_experiment, Signal};

    #[test]
    fn schedule_adds_breakpoints_off_the_grid_and_snaps_those_on_it() {
        let mut s = default_experiment();
        s.stop_time = 1.0;
        s.output_interval = 0.1;
        s.inputs = vec![
            (
                0,
                Signal::Step {
                    time: 0.3,
                    from: 0.0,
                    to: 1.0,
                },
            ),
            (
                1,
                Signal::Step {
                    time: 0.35,
                    from: 0.0,
                    to: 1.0,
                },
            ),
        ];
        let p = schedule(&s);
        assert_eq!(p.len(), 12);
        assert_eq!(p[0], (0.0, 0.0));
        assert_eq!(p[11], (1.0, 1.0));
        // 3 · 0.1 = 0.30000000000000004: evaluated at the step's own 0.3.
        assert_eq!(p[3].1, 0.3);
        assert_eq!(p[4], (0.35, 0.35));
        // A span that is not a multiple of the interval ends with a shorter step.
        s.stop_time = 0.25;
        s.inputs.clear();
        let p = schedule(&s);
        assert_eq!(
            p.iter().map(|x| x.0).collect::<Vec<_>>(),
            [0.0, 0.1, 0.2, 0.25]
        );
    }
}
