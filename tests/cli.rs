//! The command line (`cargo fmu ...` = target/release/servo-fmu): shipped scenarios produce
//! CSV and PNG with the expected columns and physically sane values, scenario files (TOML and
//! JSON, tables and shapes) drive the inputs, bad files get the promised sentences.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use servo_cylinder::fmi2::{Causality, Model};
use servo_cylinder::ExportedModel;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_servo-fmu"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("servo-fmu-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str], dir: &Path) -> Output {
    let out = bin()
        .args(args)
        .args(["--out-dir", dir.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    out
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A CSV as (header names without units, columns).
struct Csv {
    names: Vec<String>,
    header: String,
    cols: Vec<Vec<f64>>,
}

impl Csv {
    fn read(path: &Path) -> Csv {
        let s = std::fs::read_to_string(path).unwrap();
        let mut lines = s.lines();
        let header = lines.next().unwrap().to_string();
        let names: Vec<String> = header
            .split(',')
            .map(|h| h.split(" [").next().unwrap().to_string())
            .collect();
        let mut cols = vec![vec![]; names.len()];
        for l in lines {
            let vals: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(vals.len(), names.len(), "{l}");
            for (c, v) in cols.iter_mut().zip(vals) {
                c.push(v);
            }
        }
        Csv {
            names,
            header,
            cols,
        }
    }

    fn col(&self, n: &str) -> &[f64] {
        let i = self
            .names
            .iter()
            .position(|x| x == n)
            .unwrap_or_else(|| panic!("no column {n} in {}", self.header));
        &self.cols[i]
    }

    fn at(&self, n: &str, t: f64) -> f64 {
        let time = self.col("time");
        let i = time
            .iter()
            .position(|&x| (x - t).abs() < 1e-9)
            .unwrap_or_else(|| panic!("no row at t = {t}"));
        self.col(n)[i]
    }
}

fn outputs() -> Vec<(&'static str, &'static str)> {
    ExportedModel::variables()
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| (v.name, v.unit))
        .collect()
}

fn expected_header(inputs: &[&str]) -> String {
    let mut h = String::from("time");
    for n in inputs {
        let v = ExportedModel::variables()
            .iter()
            .find(|v| v.name == *n)
            .unwrap();
        h.push_str(&format!(",{} [{}]", v.name, v.unit));
    }
    for (n, u) in outputs() {
        h.push_str(&format!(",{n} [{u}]"));
    }
    h
}

/// Decodes the PNG to RGB; checks its size and that it shows the first two series colours.
fn check_png(path: &Path) {
    let f = std::fs::File::open(path).unwrap();
    let mut dec = png::Decoder::new(std::io::BufReader::new(f));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (1000, 1100));
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let px = &buf[..info.buffer_size()];
    let count = |c: [u8; 3]| px.chunks_exact(3).filter(|p| *p == c).count();
    let white = count([255, 255, 255]);
    assert!(white > px.len() / 3 / 2, "mostly white background");
    for c in [[31, 119, 180], [255, 127, 14]] {
        assert!(
            count(c) > 2000,
            "series colour {c:?} drawn ({} px)",
            count(c)
        );
    }
    let size = std::fs::metadata(path).unwrap().len();
    assert!(size < 200_000, "PNG of {size} bytes");
}

fn finite_and_positive_pressures(c: &Csv) {
    for (i, col) in c.cols.iter().enumerate() {
        assert!(col.iter().all(|v| v.is_finite()), "{} finite", c.names[i]);
    }
    for p in ["p_A", "p_B", "p_supply"] {
        assert!(
            c.col(p).iter().all(|&x| x > 0.0 && x < 1e9),
            "{p} in (0, 1e9) Pa"
        );
    }
    let t = c.col("time");
    assert!(t.windows(2).all(|w| w[1] > w[0]), "time increases");
}

#[test]
fn list_names_the_shipped_scenarios_and_show_prints_them() {
    let out = bin().arg("list").output().unwrap();
    assert!(out.status.success());
    let s = text(&out.stdout);
    for n in [
        "default",
        "open-loop-step",
        "closed-loop-step",
        "sine-tracking",
    ] {
        assert!(s.contains(n), "{s}");
    }
    let out = bin().args(["show", "closed-loop-step"]).output().unwrap();
    let file = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/closed-loop-step.toml"
    ))
    .unwrap();
    assert_eq!(text(&out.stdout), file);
}

#[test]
fn default_experiment_keeps_its_csv_columns_and_draws_a_png() {
    let d = tmp("default");
    let out = run(&["run", "default"], &d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let s = text(&out.stdout);
    assert!(s.contains("default experiment: 0 s to 2 s, 2000 communication steps of 0.001 s"));
    let c = Csv::read(&d.join("default.csv"));
    assert_eq!(c.header, expected_header(&[]));
    assert_eq!(c.col("time").len(), 2001);
    finite_and_positive_pressures(&c);
    // The default experiment's story: the piston ends at the extended stop, chamber A at supply.
    assert!((c.at("y", 2.0) - 0.3).abs() < 1e-12);
    assert!((c.at("p_A", 2.0) - 21e6).abs() < 0.01e6);
    check_png(&d.join("default.png"));
}

#[test]
fn open_loop_step_moves_the_piston_only_after_the_step() {
    let d = tmp("open");
    let out = run(&["run", "open-loop-step"], &d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let c = Csv::read(&d.join("open-loop-step.csv"));
    assert_eq!(c.header, expected_header(&["u"]));
    finite_and_positive_pressures(&c);
    assert_eq!(c.at("u", 0.099), 0.0);
    assert_eq!(c.at("u", 0.1), 0.5);
    assert!(
        c.at("x_v", 0.099).abs() < 1e-9,
        "spool centred before the step"
    );
    assert!(
        (c.at("y", 0.1) - 0.1).abs() < 1e-3,
        "piston held before the step"
    );
    // Half opening: extends at ~0.2 m/s to the stop (0.3 m), spool at half stroke.
    assert!((c.at("v", 0.5) - 0.196).abs() < 0.01, "{}", c.at("v", 0.5));
    assert!((c.at("x_v", 1.0) - 0.5e-3).abs() < 1e-9);
    assert_eq!(c.at("y", 2.0), 0.3);
    check_png(&d.join("open-loop-step.png"));
}

#[test]
fn closed_loop_step_reproduces_the_benchmark() {
    let d = tmp("closed");
    let out = run(&["run", "closed-loop-step"], &d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let c = Csv::read(&d.join("closed-loop-step.csv"));
    assert_eq!(c.header, expected_header(&["F_ext", "p_T", "y_ref"]));
    finite_and_positive_pressures(&c);
    assert_eq!(c.col("time").len(), 3001);
    assert_eq!((c.at("y_ref", 0.999), c.at("y_ref", 1.0)), (0.2, 0.7));
    let t = c.col("time");
    let y = c.col("y");
    let mean = |from: f64, to: f64, v: &[f64]| {
        let s: Vec<f64> = t
            .iter()
            .zip(v)
            .filter(|(t, _)| **t > from && **t <= to)
            .map(|x| *x.1)
            .collect();
        s.iter().sum::<f64>() / s.len() as f64
    };
    assert!((mean(0.8, 1.0, y) - 0.2).abs() < 0.02);
    assert!((mean(2.0, 3.0, y) - 0.7).abs() < 0.01);
    let max = |n: &str| c.col(n).iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let min = |n: &str| c.col(n).iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(
        max("p_B") > 70e6 && max("p_B") < 100e6,
        "p_B peak {}",
        max("p_B")
    );
    assert!(
        min("p_A") < 1e3 && min("p_B") < 1e3,
        "both chambers cavitate"
    );
    let v_peak = max("v").max(-min("v"));
    assert!(v_peak > 8.0 && v_peak < 12.5, "{v_peak}");
    assert!(c.col("u_valve").iter().all(|u| u.abs() <= 1.0));
    assert!(max("u_valve") == 1.0, "the valve saturates");
    check_png(&d.join("closed-loop-step.png"));
}

#[test]
fn sine_tracking_follows_the_filtered_demand() {
    let d = tmp("sine");
    let out = run(&["run", "sine-tracking"], &d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let c = Csv::read(&d.join("sine-tracking.csv"));
    assert_eq!(c.header, expected_header(&["y_ref"]));
    finite_and_positive_pressures(&c);
    let t = c.col("time");
    for (k, (&ti, &r)) in t.iter().zip(c.col("y_ref")).enumerate() {
        let want = 0.15 + 0.05 * (2.0 * std::f64::consts::PI * ti).sin();
        assert!((r - want).abs() < 1e-15, "row {k}");
    }
    let (y, y_d) = (c.col("y"), c.col("y_d"));
    let late: Vec<usize> = (0..t.len()).filter(|&i| t[i] >= 1.0).collect();
    let err = late
        .iter()
        .map(|&i| (y[i] - y_d[i]).abs())
        .fold(0.0, f64::max);
    assert!(err < 2e-3, "y follows y_d within 2 mm (max {err})");
    let (lo, hi) = late
        .iter()
        .fold((1.0f64, 0.0f64), |(a, b), &i| (a.min(y[i]), b.max(y[i])));
    assert!(
        lo > 0.095 && lo < 0.11 && hi > 0.19 && hi < 0.205,
        "{lo} {hi}"
    );
    check_png(&d.join("sine-tracking.png"));
}

#[test]
fn a_json_file_with_a_table_and_a_ramp_drives_the_inputs() {
    let d = tmp("json");
    let f = d.join("table.json");
    std::fs::write(
        &f,
        r#"{
  "name": "table-test",
  "stop_time": 0.3,
  "output_interval": 0.02,
  "parameters": { "load.m": 150, "control.mode": 1 },
  "inputs": {
    "u": [[0, 0], [0.05, 0], [0.05, 0.3], [0.2, 0.3], [0.3, -0.2]],
    "F_ext": { "shape": "ramp", "start": 0.1, "end": 0.2, "from": 1000, "to": 0 }
  }
}"#,
    )
    .unwrap();
    let out = run(&["run", f.to_str().unwrap(), "--no-plot"], &d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(!d.join("table-test.png").exists(), "--no-plot");
    let c = Csv::read(&d.join("table-test.csv"));
    assert_eq!(c.header, expected_header(&["u", "F_ext"]));
    // The jump at 0.05 s is off the 0.02 s grid: a communication point is added there.
    assert_eq!(c.at("u", 0.04), 0.0);
    assert_eq!(c.at("u", 0.05), 0.3);
    assert_eq!(c.col("time").len(), 17);
    assert!((c.at("u", 0.26) - 0.0).abs() < 1e-12);
    assert!((c.at("F_ext", 0.16) - 400.0).abs() < 1e-9);
    // The FMU moved the input linearly within the steps: the spool follows u from above 0.2 s.
    assert!(c.at("x_v", 0.3) < 0.0 && c.at("x_v", 0.2) > 0.2e-3);
    assert!(
        c.at("u_valve", 0.3) < -0.15,
        "u_valve at the end of the last ramp step"
    );
}

#[test]
fn set_overrides_a_parameter_and_a_constant_input() {
    let d = tmp("set");
    let out = run(
        &[
            "run",
            "open-loop-step",
            "--set",
            "F_ext=-500",
            "--set",
            "load.m=300",
            "--stop-time",
            "0.5",
            "--no-plot",
        ],
        &d,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let c = Csv::read(&d.join("open-loop-step.csv"));
    assert_eq!(c.header, expected_header(&["u", "F_ext"]));
    assert_eq!(c.col("time").len(), 501);
    assert!(c.col("F_ext").iter().all(|&f| f == -500.0));
}

#[test]
fn long_runs_show_progress() {
    let d = tmp("progress");
    let out = bin()
        .args(["run", "open-loop-step", "--no-plot", "--out-dir"])
        .arg(&d)
        .env("SERVO_FMU_PROGRESS_AFTER", "0")
        .output()
        .unwrap();
    assert!(out.status.success());
    let err = text(&out.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| l.contains(" % (t = ")).collect();
    assert!(lines.len() >= 9, "{err}");
    assert!(lines
        .last()
        .unwrap()
        .starts_with("open-loop-step: 100 % (t = 2.000 s of 2 s)"));
    let quiet = run(&["run", "open-loop-step", "--no-plot"], &d);
    assert!(!text(&quiet.stderr).contains(" % (t = "));
}

/// Runs a bad file; it must fail, say each of `wanted`, and write no CSV.
fn refused(name: &str, content: &str, wanted: &[&str]) {
    let d = tmp(&format!("bad-{name}"));
    let f = d.join(name);
    std::fs::write(&f, content).unwrap();
    let out = run(&["run", f.to_str().unwrap()], &d);
    let err = text(&out.stderr);
    assert!(!out.status.success(), "{name} accepted");
    for w in wanted {
        assert!(err.contains(w), "{name}: {w:?} not in {err:?}");
    }
    let csvs = std::fs::read_dir(&d)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "csv")
        })
        .count();
    assert_eq!(csvs, 0, "{name}: no results for a refused file");
}

#[test]
fn bad_scenario_files_say_which_key_which_value_and_what_is_allowed() {
    refused(
        "typo.toml",
        "stop_time = 1\n[parameters]\n\"friction.Fc\" = 3\n",
        &[
            "typo.toml: parameters.friction.Fc: the FMU has no parameter named friction.Fc",
            "close names: friction.F_c",
        ],
    );
    refused(
        "range.json",
        r#"{"stop_time": 1, "parameters": {"load.m": -1}}"#,
        &["range.json: parameters.load.m: load.m = -1 kg is below its minimum 0.001 kg"],
    );
    refused(
        "item.toml",
        "stop_time = 1\n[parameters]\n\"supply.model\" = \"pump\"\n",
        &[
            "parameters.supply.model: \"pump\" is not an item",
            "1 = \"ideal_source\", 2 = \"fixed_pump\", 3 = \"compensated_pump\"",
        ],
    );
    refused(
        "shape.json",
        r#"{"stop_time": 1, "inputs": {"y_ref": {"shape": "sin", "offset": 0.1}}}"#,
        &[
            "inputs.y_ref: shape = \"sin\" is not a shape",
            "{ shape = \"sine\", offset, amplitude, frequency, [phase] }",
            "close names: sine",
        ],
    );
    refused(
        "input.toml",
        "stop_time = 1\n[inputs]\nu = { shape = \"step\", time = 0.5, from = 0, to = 1.5 }\n",
        &["inputs.u: to 1.5 is not allowed: u = 1.5 1 is above its maximum 1 1"],
    );
    refused(
        "key.toml",
        "stop_time = 1\noutput_intervall = 0.01\n",
        &[
            "key.toml: output_intervall: unknown key",
            "close names: output_interval",
        ],
    );
    refused(
        "syntax.json",
        "{\"stop_time\": 1,\n \"inputs\": {\"u\" 0.5}}",
        &["syntax.json: not valid JSON", "line 2"],
    );
    refused(
        "time.toml",
        "stop_time = -1\n",
        &["time.toml: stop_time: -1 s must be greater than start_time = 0 s"],
    );
    // Checked by the FMU itself at fmi2ExitInitializationMode, its sentence passed on.
    refused(
        "friction.toml",
        "stop_time = 1\n[parameters]\n\"friction.F_c\" = 500\n",
        &[
            "the FMU refused the scenario at initialization",
            "friction.F_c = 500 N exceeds friction.F_s = 400 N",
        ],
    );
}

#[test]
fn unknown_scenarios_and_options_are_refused_with_the_choices() {
    let out = bin().args(["run", "closed-loop"]).output().unwrap();
    assert!(!out.status.success());
    let e = text(&out.stderr);
    assert!(
        e.contains("no scenario named closed-loop") && e.contains("close names: closed-loop-step"),
        "{e}"
    );
    let out = bin()
        .args(["run", "default", "--frobnicate"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(text(&out.stderr).contains("unknown option --frobnicate"));
}

#[test]
fn doc_writes_the_documentation_page() {
    let d = tmp("doc");
    let f = d.join("index.html");
    let out = bin()
        .args(["doc", "--out", f.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success());
    let html = std::fs::read_to_string(&f).unwrap();
    for v in ExportedModel::variables().iter() {
        assert!(
            html.contains(&format!("<tr id=\"var-{}\">", v.name)),
            "{}",
            v.name
        );
    }
}
