//! The FMU's win64 binary (`binaries/win64/ServoCylinder.dll`, Windows 10 or later).
//!
//! rustup's toolchain here has no Windows target, so `tools/win64/build.sh` cross-compiles the
//! library with Debian's Rust and mingw-w64 (which it installs) and caches the DLL by a hash of
//! its sources: only a changed library pays the few minutes of that build. When the toolchain
//! cannot be had, the FMUs are packaged for linux64 alone and stderr says why.
//! `SERVO_FMU_WIN64=0` skips the Windows build (a faster inner development loop).

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tools/win64/build.sh");

/// The DLL's bytes, or None after saying on stderr why the FMUs will lack binaries/win64.
pub fn binary() -> Option<Vec<u8>> {
    let missing = |why: &str| {
        eprintln!("servo-fmu: the FMUs hold binaries/linux64 only, no binaries/win64: {why}");
        None
    };
    if std::env::var("SERVO_FMU_WIN64").is_ok_and(|v| v == "0") {
        return missing("skipped (SERVO_FMU_WIN64=0)");
    }
    let mut child = match Command::new("bash")
        .arg(SCRIPT)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(c) => c,
        Err(e) => return missing(&format!("cannot run bash {SCRIPT}: {e}")),
    };
    // The script's progress passes through; its last line is the reason when it fails.
    let mut last = String::new();
    if let Some(err) = child.stderr.take() {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            eprintln!("{line}");
            last = line;
        }
    }
    let mut path = String::new();
    if let Some(mut out) = child.stdout.take() {
        let _ = out.read_to_string(&mut path);
    }
    match child.wait() {
        Ok(s) if s.success() => {}
        Ok(_) => return missing(&last),
        Err(e) => return missing(&format!("{SCRIPT}: {e}")),
    }
    let path = path.trim();
    match std::fs::read(path) {
        Ok(bytes) => Some(bytes),
        Err(e) => missing(&format!("cannot read {path}: {e}")),
    }
}
