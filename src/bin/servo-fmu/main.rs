//! `cargo fmu`: packages target/fmu/ServoCylinder.fmu and runs scenarios to CSV and PNG.
//!
//! Every run goes through the same generic FMI instance the C ABI drives (instantiate, set up,
//! set parameters and inputs, initialize, step, read outputs). See `usage()` for the commands.

#![deny(unsafe_code)]

mod doc;
mod plot;
mod run;
mod scenario;
mod win64;

use std::io::Write;
use std::path::{Path, PathBuf};

use fmi_schema::fmi2::Fmi2ModelDescription;
use servo_cylinder::fmi2::declare::Enumeration;
use servo_cylinder::fmi2::description::to_xml;
use servo_cylinder::fmi2::{Causality, Model};
use servo_cylinder::model::params::{Control, Supply};
use servo_cylinder::model::variables::{self, enum_vr, real_vr};
use servo_cylinder::ExportedModel;

use scenario::Scenario;

/// println! that does not panic when stdout is closed (`cargo fmu list | head -1`).
macro_rules! say {
    ($($arg:tt)*) => {{
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// print! likewise.
fn put(s: &str) {
    let _ = std::io::stdout().write_all(s.as_bytes());
}

fn usage() -> String {
    let names = scenario::shipped_names().join(", ");
    format!(
        "servo-fmu: the ServoCylinder FMU's packager and scenario runner (`cargo fmu ...`)

usage:
  cargo fmu                       package target/fmu/ServoCylinder.fmu, run the DefaultExperiment:
                                  target/fmu/default.csv and target/fmu/default.png
  cargo fmu package               package only (also: cargo fmu --package-only)
  cargo fmu run SCENARIO [options]
                                  run a shipped scenario ({names})
                                  or a scenario file (.toml or .json); writes NAME.csv, NAME.png
  cargo fmu list                  list the shipped scenarios
  cargo fmu show NAME             print a shipped scenario's TOML (a start for your own file)
  cargo fmu doc [--out FILE]      write the FMU's documentation/index.html (default: stdout)
  cargo fmu --variables-md        print the variable table of docs/variables.md
  cargo fmu variables             print every declared variable as JSON (name, value reference,
                                  unit, start, range, description, enumeration items)
  cargo fmu model-description     write each FMU's modelDescription.xml into modelDescription/
                                  (the checked-in copies a test compares with the declarations)

run options:
  --out-dir DIR                   where NAME.csv and NAME.png go (default: target/fmu)
  --set NAME=VALUE                set a parameter or a constant input (repeatable), e.g.
                                  --set load.m=200 --set control.mode=pi_spool
  --stop-time T                   override the scenario's stop time [s]
  --output-interval H             override its output (communication) interval [s]
  --no-plot                       write the CSV only
  --quiet                         no progress indication

Scenario files: see the README (section \"Command line\") and scenarios/*.toml.
"
    )
}

/// `cargo run` builds the library only as an rlib for the binary; build the cdylib too.
fn build_cdylib() -> Result<(), String> {
    let Ok(cargo) = std::env::var("CARGO") else {
        return Ok(());
    };
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml");
    let status = std::process::Command::new(cargo)
        .args(["build", "--release", "--lib", "--manifest-path", manifest])
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    status
        .success()
        .then_some(())
        .ok_or_else(|| "cargo build --release --lib failed".into())
}

/// Packages ServoCylinder.fmu and one FMU per variant (ServoCylinder_EHSV.fmu, ...): the same
/// binary and documentation, each with its own modelDescription.xml. Returns their paths, the
/// full FMU first.
fn package(release_dir: &Path, fmu_dir: &Path) -> Result<Vec<PathBuf>, String> {
    build_cdylib()?;
    let so = release_dir.join("libservo_cylinder.so");
    let binary = std::fs::read(&so)
        .map_err(|e| format!("cannot read {}: {e} (build with --release)", so.display()))?;
    std::fs::create_dir_all(fmu_dir).map_err(|e| e.to_string())?;
    let dll = win64::binary();
    let mut paths = Vec::new();
    for (name, md) in model_descriptions()? {
        let xml = to_xml(&md)?;
        let path = fmu_dir.join(format!("{name}.fmu"));
        let file = std::fs::File::create(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut zip = zip::ZipWriter::new(file);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        let mut add = |name: &str, data: &[u8]| -> Result<(), String> {
            zip.start_file(name, opts).map_err(|e| e.to_string())?;
            zip.write_all(data).map_err(|e| e.to_string())
        };
        add("modelDescription.xml", xml.as_bytes())?;
        // Every variant loads the one binary (its modelIdentifier is the same).
        add(
            &format!("binaries/linux64/{}.so", variables::MODEL_IDENTIFIER),
            &binary,
        )?;
        if let Some(dll) = &dll {
            add(
                &format!("binaries/win64/{}.dll", variables::MODEL_IDENTIFIER),
                dll,
            )?;
        }
        // FMI 2.0 §2.3: documentation/index.html is the entry point.
        add("documentation/index.html", doc::index_html(&md).as_bytes())?;
        add("documentation/model.md", doc::MODEL_MD.as_bytes())?;
        add(
            "documentation/parameterisation.md",
            doc::PARAMETERISATION_MD.as_bytes(),
        )?;
        zip.finish().map_err(|e| e.to_string())?;
        paths.push(path);
    }
    Ok(paths)
}

/// The model descriptions of the full FMU and of each variant, built from the declarations.
fn model_descriptions() -> Result<Vec<(&'static str, Fmi2ModelDescription)>, String> {
    let full = std::iter::once((variables::MODEL_NAME, variables::model_description(None)));
    let variants = ExportedModel::variants().iter().map(|v| {
        (
            v.decl.model_name,
            variables::model_description(Some(&v.decl)),
        )
    });
    full.chain(variants)
        .map(|(name, md)| md.map(|md| (name, md)))
        .collect()
}

/// Writes each FMU's modelDescription.xml into `dir` (the checked-in copies under
/// modelDescription/, which a test compares with the declarations).
fn write_model_descriptions(dir: &Path) -> Result<(), String> {
    for (name, md) in model_descriptions()? {
        let path = dir.join(format!("{name}.xml"));
        std::fs::write(&path, to_xml(&md)?).map_err(|e| format!("{}: {e}", path.display()))?;
        say!("model description: {}", path.display());
    }
    Ok(())
}

/// The declared variables as JSON, in the model description's order: what `cargo fmu
/// variables` prints for scripts and the tests (name look-ups, units, ranges, items).
fn variables_json() -> String {
    use servo_cylinder::fmi2::description::enum_description;
    use servo_cylinder::fmi2::Causality as C;
    let lim = |x: f64| {
        if x.is_finite() {
            serde_json::json!(x)
        } else {
            serde_json::Value::Null
        }
    };
    let mut rows: Vec<serde_json::Value> = ExportedModel::variables()
        .iter()
        .map(|v| {
            let state = ExportedModel::STATES.iter().find(|s| s.vr == v.vr);
            serde_json::json!({
                "name": v.name,
                "vr": v.vr,
                "type": "Real",
                "causality": match v.causality {
                    C::Input => "input",
                    C::Output => "output",
                    C::Parameter => "parameter",
                    C::Local => "local",
                },
                "variability": format!("{:?}", v.variability).to_lowercase(),
                "unit": v.unit,
                "start": matches!(v.causality, C::Input | C::Parameter).then_some(v.start),
                "min": lim(v.min),
                "min_exclusive": v.min_exclusive,
                "max": lim(v.max),
                "nominal": state.map(|s| s.nominal),
                "description": v.description,
            })
        })
        .collect();
    rows.extend(ExportedModel::enum_variables().iter().map(|e| {
        serde_json::json!({
            "name": e.name,
            "vr": e.vr,
            "type": "Integer",
            "causality": "parameter",
            "variability": "fixed",
            "enumeration": e.type_name,
            "items": e.items,
            "start": e.start,
            "min": 1,
            "max": e.items.len(),
            "description": enum_description(e),
        })
    }));
    serde_json::to_string_pretty(&rows).unwrap_or_default()
}

/// What `run` was asked for.
struct RunArgs {
    scenario: String,
    out_dir: Option<PathBuf>,
    overrides: Vec<(String, serde_json::Value)>,
    stop_time: Option<f64>,
    output_interval: Option<f64>,
    plot: bool,
    progress: bool,
}

fn number_arg(flag: &str, v: Option<&String>) -> Result<f64, String> {
    let v = v.ok_or_else(|| format!("{flag} needs a value in seconds"))?;
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| format!("{flag} {v}: not a number of seconds"))
}

fn parse_run(args: &[String]) -> Result<RunArgs, String> {
    let mut r = RunArgs {
        scenario: String::new(),
        out_dir: None,
        overrides: vec![],
        stop_time: None,
        output_interval: None,
        plot: true,
        progress: true,
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out-dir" | "-o" => {
                r.out_dir = Some(PathBuf::from(
                    it.next().ok_or("--out-dir needs a directory")?,
                ))
            }
            "--set" => r.overrides.push(scenario::parse_override(
                it.next().ok_or("--set needs NAME=VALUE")?,
            )?),
            "--stop-time" => r.stop_time = Some(number_arg(a, it.next())?),
            "--output-interval" => r.output_interval = Some(number_arg(a, it.next())?),
            "--no-plot" => r.plot = false,
            "--quiet" | "-q" => r.progress = false,
            s if s.starts_with('-') => {
                return Err(format!(
                    "run: unknown option {s}; the options are --out-dir, --set, --stop-time, --output-interval, --no-plot, --quiet"
                ))
            }
            s if r.scenario.is_empty() => r.scenario = s.to_string(),
            s => {
                return Err(format!(
                    "run: one scenario at a time (got {} and {s})",
                    r.scenario
                ))
            }
        }
    }
    if r.scenario.is_empty() {
        return Err(format!(
            "run: which scenario? one of {} or a .toml/.json file",
            scenario::shipped_names().join(", ")
        ));
    }
    Ok(r)
}

/// Applies the command-line overrides of times, re-checking them as a file's would be.
fn with_times(mut s: Scenario, a: &RunArgs) -> Result<Scenario, String> {
    if let Some(t) = a.stop_time {
        if t <= s.start_time {
            return Err(format!(
                "--stop-time {t}: must be greater than the start time {} s",
                s.start_time
            ));
        }
        s.stop_time = t;
        s.output_interval = s.output_interval.min(t - s.start_time);
    }
    if let Some(h) = a.output_interval {
        if !(h > 0.0 && h <= s.stop_time - s.start_time) {
            return Err(format!(
                "--output-interval {h}: must be greater than 0 s and at most the run's {} s",
                s.stop_time - s.start_time
            ));
        }
        s.output_interval = h;
    }
    if (s.stop_time - s.start_time) / s.output_interval > 1e7 {
        return Err("more than 1e7 communication points: choose a longer output interval".into());
    }
    Ok(s)
}

fn file_stem(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "scenario".into()
    } else {
        s
    }
}

fn plot_spec(s: &Scenario) -> plot::Spec {
    let enum_value = |name: &str| {
        let vr_ = enum_vr(name).expect("a declared enumeration");
        s.integers
            .iter()
            .find(|(v, _)| *v == vr_)
            .map(|x| x.1)
            .unwrap_or(ExportedModel::enum_variables()[vr_ as usize].start)
    };
    let x_max_vr = real_vr("valve.x_max").expect("a declared parameter");
    let x_max = s
        .reals
        .iter()
        .find(|(v, _)| *v == x_max_vr)
        .map(|x| x.1)
        .unwrap_or(ExportedModel::variables()[x_max_vr as usize].start);
    let mut title = format!("{} — {}", variables::MODEL_IDENTIFIER, s.name);
    if !s.description.is_empty() {
        title.push_str(": ");
        title.push_str(&s.description);
    }
    if title.chars().count() > 100 {
        title = title.chars().take(97).collect::<String>() + "...";
    }
    plot::Spec {
        title,
        show_y_d: enum_value("control.mode") == Control::PidFeedforward.index(),
        show_pump: enum_value("supply.model") != Supply::IdealSource.index(),
        x_max,
    }
}

/// Runs a scenario, writes DIR/STEM.csv (and .png), prints a summary.
fn run_and_write(s: &Scenario, dir: &Path, plot: bool, progress: bool) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let stem = file_stem(&s.name);
    let csv = dir.join(format!("{stem}.csv"));
    let png = dir.join(format!("{stem}.png"));
    let r = run::run(s, progress)?;
    std::fs::write(&csv, r.csv()).map_err(|e| format!("{}: {e}", csv.display()))?;
    if plot && r.rows.len() >= 2 {
        plot::write(&png, &r, &plot_spec(s))?;
    }
    let n = r.rows.len().saturating_sub(1);
    let what = if s.name == "default" {
        "default experiment".to_string()
    } else {
        format!("scenario {}", s.name)
    };
    say!(
        "{what}: {} s to {} s, {n} communication steps of {} s, {:.1} ms wall",
        s.start_time,
        s.stop_time,
        s.output_interval,
        r.wall.as_secs_f64() * 1e3
    );
    let st = r.stats;
    say!(
        "solver: {} internal steps ({} rejected, {} explicit), {} mode switches, {} cavitation knees, {} right-hand sides, {} Jacobians",
        st.steps, st.rejected, st.explicit_steps, st.events, st.kinks, st.rhs_evals, st.jacobians
    );
    if let Some(last) = r.rows.last() {
        let first_out = r.columns.len()
            - ExportedModel::variables()
                .iter()
                .filter(|v| v.causality == Causality::Output)
                .count();
        for (c, x) in r.columns.iter().zip(last).skip(first_out) {
            say!("  {:<8} = {x:>14.6e} {}", c.name, c.unit);
        }
    }
    say!("results: {}", csv.display());
    if plot && r.rows.len() >= 2 {
        say!("plot: {}", png.display());
    }
    match r.failure {
        Some(f) => Err(format!("{f} (the CSV holds the run up to there)")),
        None => Ok(()),
    }
}

fn list() {
    say!("shipped scenarios (cargo fmu run NAME; cargo fmu show NAME prints one):");
    let d = scenario::default_experiment();
    say!("  {:<18} {}", "default", d.description);
    for s in scenario::SHIPPED {
        let sc = scenario::load(s.name, &[]);
        let desc = sc.map(|x| x.description).unwrap_or_else(|e| e);
        say!("  {:<18} {desc} (scenarios/{})", s.name, s.file);
    }
}

fn show(name: &str) -> Result<(), String> {
    let key = name.trim().to_lowercase().replace([' ', '_'], "-");
    if key == "default" {
        let d = scenario::default_experiment();
        put(&format!(
            "# {}\nname = \"default\"\nstop_time = {:?}\noutput_interval = {:?}\ntolerance = {:?}\n\n[parameters]\n\n[inputs]\n",
            d.description, d.stop_time, d.output_interval, d.tolerance
        ));
        return Ok(());
    }
    match scenario::SHIPPED.iter().find(|s| s.name == key) {
        Some(s) => {
            put(s.text);
            Ok(())
        }
        None => Err(format!(
            "show: no shipped scenario {name}; they are {}",
            scenario::shipped_names().join(", ")
        )),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--variables-md") {
        put(&servo_cylinder::fmi2::variables_markdown(
            ExportedModel::variables(),
            ExportedModel::enum_variables(),
        ));
        return;
    }
    let exe = std::env::current_exe().expect("own path");
    let release_dir = exe.parent().expect("target/release").to_path_buf();
    let fmu_dir = release_dir.parent().expect("target").join("fmu");
    // `--package-only` anywhere (as scripts have always passed it) only packages.
    let sub = if args.iter().any(|a| a == "--package-only") {
        "package"
    } else {
        args.first().map(String::as_str).unwrap_or("")
    };
    let result = match sub {
        "help" | "--help" | "-h" => {
            put(&usage());
            Ok(())
        }
        "list" => {
            list();
            Ok(())
        }
        "show" => match args.get(1) {
            Some(n) => show(n),
            None => Err("show: which scenario?".into()),
        },
        "variables" => {
            put(&variables_json());
            Ok(())
        }
        "model-description" => {
            let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("modelDescription");
            write_model_descriptions(&dir)
        }
        "doc" => {
            let html = match variables::model_description(None) {
                Ok(md) => doc::index_html(&md),
                Err(e) => {
                    eprintln!("servo-fmu: {e}");
                    std::process::exit(1);
                }
            };
            match (args.get(1).map(String::as_str), args.get(2)) {
                (Some("--out"), Some(f)) => std::fs::write(f, html)
                    .map_err(|e| format!("{f}: {e}"))
                    .map(|_| say!("documentation: {f}")),
                (None, _) => {
                    put(&html);
                    Ok(())
                }
                _ => Err("doc: usage: doc [--out FILE]".into()),
            }
        }
        "run" => parse_run(&args[1..]).and_then(|a| {
            let s = scenario::load(&a.scenario, &a.overrides).and_then(|s| with_times(s, &a))?;
            let dir = a.out_dir.clone().unwrap_or_else(|| fmu_dir.clone());
            run_and_write(&s, &dir, a.plot, a.progress)
        }),
        "package" | "" => package(&release_dir, &fmu_dir).and_then(|fmus| {
            for fmu in fmus {
                say!("packaged {}", fmu.display());
            }
            if sub.is_empty() {
                run_and_write(&scenario::default_experiment(), &fmu_dir, true, true)
            } else {
                Ok(())
            }
        }),
        other => Err(format!(
            "unknown command {other}; the commands are run, list, show, doc, package (none: package and run the default experiment); see cargo fmu help"
        )),
    };
    if let Err(e) = result {
        eprintln!("servo-fmu: {e}");
        std::process::exit(1);
    }
}
