//! `cargo fmu`: packages target/fmu/ServoCylinder.fmu and runs its default experiment.
//!
//! The run goes through the same generic FMI instance the C ABI drives (instantiate, set up,
//! initialize, step at the DefaultExperiment step size, read outputs) and writes a CSV.

use std::io::Write;
use std::path::{Path, PathBuf};

use servo_cylinder::fmi2::instance::Instance;
use servo_cylinder::fmi2::{Causality, Model, Status};
use servo_cylinder::model::variables::{self, MODEL_DESCRIPTION_XML};
use servo_cylinder::ExportedModel;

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

fn package(release_dir: &Path, fmu_dir: &Path) -> Result<PathBuf, String> {
    build_cdylib()?;
    let so = release_dir.join("libservo_cylinder.so");
    let binary = std::fs::read(&so)
        .map_err(|e| format!("cannot read {}: {e} (build with --release)", so.display()))?;
    std::fs::create_dir_all(fmu_dir).map_err(|e| e.to_string())?;
    let path = fmu_dir.join(format!("{}.fmu", variables::MODEL_IDENTIFIER));
    let file = std::fs::File::create(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let mut add = |name: &str, data: &[u8]| -> Result<(), String> {
        zip.start_file(name, opts).map_err(|e| e.to_string())?;
        zip.write_all(data).map_err(|e| e.to_string())
    };
    add("modelDescription.xml", MODEL_DESCRIPTION_XML.as_bytes())?;
    add(
        &format!("binaries/linux64/{}.so", variables::MODEL_IDENTIFIER),
        &binary,
    )?;
    add(
        "documentation/model.md",
        include_str!("../../docs/model.md").as_bytes(),
    )?;
    zip.finish().map_err(|e| e.to_string())?;
    Ok(path)
}

fn check(what: &str, s: Status) -> Result<(), String> {
    if s <= Status::Warning {
        Ok(())
    } else {
        Err(format!("{what} returned {s:?}"))
    }
}

/// The DefaultExperiment, as fmpy.simulate_fmu runs it with no options.
fn run_default(csv: &Path) -> Result<(), String> {
    let sink = Box::new(|s: Status, cat: &str, msg: &str| eprintln!("[{s:?}] {cat}: {msg}"));
    let mut inst =
        Instance::<ExportedModel>::new(ExportedModel::INSTANTIATION_TOKEN, None, Some(sink), false)
            .map_err(|(_, e)| e)?;
    let (t0, t1, h) = (
        variables::DEFAULT_START_TIME,
        variables::DEFAULT_STOP_TIME,
        variables::DEFAULT_STEP_SIZE,
    );
    check(
        "fmi2SetupExperiment",
        inst.setup_experiment(Some(variables::DEFAULT_TOLERANCE), t0, Some(t1)),
    )?;
    check(
        "fmi2EnterInitializationMode",
        inst.enter_initialization_mode(),
    )?;
    check(
        "fmi2ExitInitializationMode",
        inst.exit_initialization_mode(),
    )?;
    let outs: Vec<_> = ExportedModel::VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    let vrs: Vec<u32> = outs.iter().map(|v| v.vr).collect();
    let mut vals = vec![0.0; vrs.len()];
    let mut out = String::from("time");
    for v in &outs {
        out.push_str(&format!(",{} [{}]", v.name, v.unit));
    }
    out.push('\n');
    let n = ((t1 - t0) / h).round() as usize;
    let wall = std::time::Instant::now();
    for k in 0..=n {
        let t = t0 + k as f64 * h;
        check("fmi2GetReal", inst.get_real(&vrs, &mut vals))?;
        out.push_str(&format!("{t}"));
        vals.iter().for_each(|v| out.push_str(&format!(",{v:e}")));
        out.push('\n');
        if k < n {
            check("fmi2DoStep", inst.do_step(t, h))?;
        }
    }
    let elapsed = wall.elapsed();
    let stats = inst.model().map(|m| m.stats()).unwrap_or_default();
    check("fmi2Terminate", inst.terminate())?;
    std::fs::write(csv, out).map_err(|e| e.to_string())?;
    println!(
        "default experiment: {t0} s to {t1} s, {n} communication steps of {h} s, {:.1} ms wall",
        elapsed.as_secs_f64() * 1e3
    );
    println!(
        "solver: {} internal steps ({} rejected), {} mode switches, {} right-hand sides, {} Jacobians",
        stats.steps, stats.rejected, stats.events, stats.rhs_evals, stats.jacobians
    );
    for (v, x) in outs.iter().zip(&vals) {
        println!("  {:<4} = {x:>14.6e} {}", v.name, v.unit);
    }
    println!("results: {}", csv.display());
    Ok(())
}

fn main() {
    if std::env::args().any(|a| a == "--variables-md") {
        print!(
            "{}",
            servo_cylinder::fmi2::variables_markdown(
                ExportedModel::VARIABLES,
                ExportedModel::ENUM_VARIABLES
            )
        );
        return;
    }
    let exe = std::env::current_exe().expect("own path");
    let release_dir = exe.parent().expect("target/release").to_path_buf();
    let fmu_dir = release_dir.parent().expect("target").join("fmu");
    let result = package(&release_dir, &fmu_dir).and_then(|fmu| {
        println!("packaged {}", fmu.display());
        if std::env::args().any(|a| a == "--package-only") {
            return Ok(());
        }
        run_default(&fmu_dir.join("default.csv"))
    });
    if let Err(e) = result {
        eprintln!("servo-fmu: {e}");
        std::process::exit(1);
    }
}
