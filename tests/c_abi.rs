//! The built shared library through its C ABI, loaded as a master loads it (dlopen): the whole
//! call sequence, misuse, FMU state round trips across instances, threads.
//!
//! Needs `target/release/libservo_cylinder.so` (built by `cargo fmu`; the test script runs it
//! first) or the path in `SERVO_CYLINDER_SO`.

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::sync::Mutex;

use libloading::Library;
use servo_cylinder::fmi2::Model;
use servo_cylinder::ExportedModel as M;

type Comp = *mut c_void;
/// The logger as the FMU calls it: the FMU always passes "%s" and one string, so a
/// non-variadic callee with that sixth argument receives it (x86_64 SysV passes the first six
/// integer arguments in registers either way).
type LoggerFn =
    extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, *const c_char);

#[repr(C)]
struct Callbacks {
    logger: Option<LoggerFn>,
    allocate: Option<extern "C" fn(usize, usize) -> *mut c_void>,
    free: Option<extern "C" fn(*mut c_void)>,
    step_finished: Option<extern "C" fn(*mut c_void, c_int)>,
    env: *mut c_void,
}

/// Each test's log lines, found through the componentEnvironment pointer.
struct Log(Mutex<Vec<String>>);

extern "C" fn logger(
    env: *mut c_void,
    name: *const c_char,
    status: c_int,
    cat: *const c_char,
    fmt: *const c_char,
    arg: *const c_char,
) {
    // SAFETY: the FMU passes NUL-terminated strings and our own Log as environment.
    unsafe {
        assert_eq!(CStr::from_ptr(fmt).to_str().unwrap(), "%s");
        assert!(!cat.is_null(), "category must never be NULL");
        let log = &*(env as *const Log);
        let line = format!(
            "{} [{status}] {}: {}",
            CStr::from_ptr(name).to_string_lossy(),
            CStr::from_ptr(cat).to_string_lossy(),
            CStr::from_ptr(arg).to_string_lossy()
        );
        log.0.lock().unwrap().push(line);
    }
}

struct Fmu {
    lib: Library,
}

macro_rules! sym {
    ($fmu:expr, $name:literal, $ty:ty) => {
        // SAFETY: the symbol has this C signature in FMI 2.0.
        *unsafe { $fmu.lib.get::<$ty>($name) }.expect("symbol")
    };
}

type Status = c_int;
const OK: Status = 0;
const DISCARD: Status = 2;
const ERROR: Status = 3;

impl Fmu {
    fn load() -> Fmu {
        let path = std::env::var("SERVO_CYLINDER_SO").unwrap_or_else(|_| {
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/target/release/libservo_cylinder.so"
            )
            .into()
        });
        assert!(
            std::path::Path::new(&path).exists(),
            "{path} missing: run `cargo fmu` first"
        );
        // SAFETY: loading our own library, whose initialisers are Rust's.
        Fmu {
            lib: unsafe { Library::new(&path) }.expect("dlopen"),
        }
    }

    fn instantiate(&self, name: &str, guid: &str, cb: &Callbacks) -> Comp {
        self.instantiate_as(name, guid, cb, 1)
    }
    /// fmuType 0 = model exchange, 1 = co-simulation.
    fn instantiate_as(&self, name: &str, guid: &str, cb: &Callbacks, fmu_type: c_int) -> Comp {
        let f = sym!(
            self,
            b"fmi2Instantiate",
            unsafe extern "C" fn(
                *const c_char,
                c_int,
                *const c_char,
                *const c_char,
                *const Callbacks,
                c_int,
                c_int,
            ) -> Comp
        );
        let (n, g) = (CString::new(name).unwrap(), CString::new(guid).unwrap());
        let uri = c"file:///tmp/Servo%20Cylinder/resources";
        // SAFETY: valid C strings and callbacks that outlive the instance.
        unsafe { f(n.as_ptr(), fmu_type, g.as_ptr(), uri.as_ptr(), cb, 0, 1) }
    }
    fn setup(&self, c: Comp, tol: f64, stop: f64) -> Status {
        let f = sym!(
            self,
            b"fmi2SetupExperiment",
            unsafe extern "C" fn(Comp, c_int, f64, f64, c_int, f64) -> Status
        );
        unsafe { f(c, 1, tol, 0.0, 1, stop) }
    }
    fn call0(&self, name: &[u8], c: Comp) -> Status {
        let f = *unsafe { self.lib.get::<unsafe extern "C" fn(Comp) -> Status>(name) }.unwrap();
        unsafe { f(c) }
    }
    fn set_real(&self, c: Comp, vr: &[u32], v: &[f64]) -> Status {
        let f = sym!(
            self,
            b"fmi2SetReal",
            unsafe extern "C" fn(Comp, *const u32, usize, *const f64) -> Status
        );
        unsafe { f(c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }
    fn get_real(&self, c: Comp, vr: &[u32], v: &mut [f64]) -> Status {
        let f = sym!(
            self,
            b"fmi2GetReal",
            unsafe extern "C" fn(Comp, *const u32, usize, *mut f64) -> Status
        );
        unsafe { f(c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) }
    }
    fn do_step(&self, c: Comp, t: f64, h: f64) -> Status {
        let f = sym!(
            self,
            b"fmi2DoStep",
            unsafe extern "C" fn(Comp, f64, f64, c_int) -> Status
        );
        unsafe { f(c, t, h, 1) }
    }
    fn free(&self, c: Comp) {
        let f = sym!(self, b"fmi2FreeInstance", unsafe extern "C" fn(Comp));
        unsafe { f(c) }
    }
    fn get_state(&self, c: Comp, s: &mut *mut c_void) -> Status {
        let f = sym!(
            self,
            b"fmi2GetFMUstate",
            unsafe extern "C" fn(Comp, *mut *mut c_void) -> Status
        );
        unsafe { f(c, s) }
    }
    fn set_state(&self, c: Comp, s: *mut c_void) -> Status {
        let f = sym!(
            self,
            b"fmi2SetFMUstate",
            unsafe extern "C" fn(Comp, *mut c_void) -> Status
        );
        unsafe { f(c, s) }
    }
    fn free_state(&self, c: Comp, s: &mut *mut c_void) -> Status {
        let f = sym!(
            self,
            b"fmi2FreeFMUstate",
            unsafe extern "C" fn(Comp, *mut *mut c_void) -> Status
        );
        unsafe { f(c, s) }
    }
    fn serialize(&self, c: Comp, s: *mut c_void) -> Vec<u8> {
        let size = sym!(
            self,
            b"fmi2SerializedFMUstateSize",
            unsafe extern "C" fn(Comp, *mut c_void, *mut usize) -> Status
        );
        let ser = sym!(
            self,
            b"fmi2SerializeFMUstate",
            unsafe extern "C" fn(Comp, *mut c_void, *mut u8, usize) -> Status
        );
        let mut n = 0;
        assert_eq!(unsafe { size(c, s, &mut n) }, OK);
        let mut buf = vec![0u8; n];
        assert_eq!(unsafe { ser(c, s, buf.as_mut_ptr(), n) }, OK);
        buf
    }
    fn deserialize(&self, c: Comp, bytes: &[u8], s: &mut *mut c_void) -> Status {
        let f = sym!(
            self,
            b"fmi2DeSerializeFMUstate",
            unsafe extern "C" fn(Comp, *const u8, usize, *mut *mut c_void) -> Status
        );
        unsafe { f(c, bytes.as_ptr(), bytes.len(), s) }
    }

    /// Instantiated, set up, initialized with `values`.
    fn ready(&self, cb: &Callbacks, values: &[(&str, f64)]) -> Comp {
        let c = self.instantiate("servo", M::INSTANTIATION_TOKEN.as_str(), cb);
        assert!(!c.is_null());
        assert_eq!(self.setup(c, 1e-6, 10.0), OK);
        assert_eq!(self.call0(b"fmi2EnterInitializationMode", c), OK);
        for (n, v) in values {
            assert_eq!(self.set_real(c, &[vr(n)], &[*v]), OK);
        }
        assert_eq!(self.call0(b"fmi2ExitInitializationMode", c), OK);
        c
    }
}

fn vr(name: &str) -> u32 {
    M::variables().iter().find(|v| v.name == name).unwrap().vr
}

fn outputs() -> Vec<u32> {
    ["y", "v", "p_A", "p_B", "q_A", "q_B", "x_v", "F_f"]
        .iter()
        .map(|n| vr(n))
        .collect()
}

fn callbacks(log: &Log) -> Callbacks {
    Callbacks {
        logger: Some(logger),
        allocate: None,
        free: None,
        step_finished: None,
        env: log as *const Log as *mut c_void,
    }
}

fn lines(log: &Log) -> Vec<String> {
    log.0.lock().unwrap().clone()
}

/// Steps from t0 to t1 with h, returning the outputs after every step.
fn run(fmu: &Fmu, c: Comp, t0: f64, t1: f64, h: f64) -> Vec<Vec<f64>> {
    let vrs = outputs();
    let n = ((t1 - t0) / h).round() as usize;
    (0..n)
        .map(|k| {
            assert_eq!(fmu.do_step(c, t0 + k as f64 * h, h), OK);
            let mut v = vec![0.0; vrs.len()];
            assert_eq!(fmu.get_real(c, &vrs, &mut v), OK);
            v
        })
        .collect()
}

#[test]
fn all_34_functions_are_exported_and_versioned() {
    let fmu = Fmu::load();
    let names = [
        "fmi2GetTypesPlatform",
        "fmi2GetVersion",
        "fmi2SetDebugLogging",
        "fmi2Instantiate",
        "fmi2FreeInstance",
        "fmi2SetupExperiment",
        "fmi2EnterInitializationMode",
        "fmi2ExitInitializationMode",
        "fmi2Terminate",
        "fmi2Reset",
        "fmi2GetReal",
        "fmi2GetInteger",
        "fmi2GetBoolean",
        "fmi2GetString",
        "fmi2SetReal",
        "fmi2SetInteger",
        "fmi2SetBoolean",
        "fmi2SetString",
        "fmi2GetFMUstate",
        "fmi2SetFMUstate",
        "fmi2FreeFMUstate",
        "fmi2SerializedFMUstateSize",
        "fmi2SerializeFMUstate",
        "fmi2DeSerializeFMUstate",
        "fmi2GetDirectionalDerivative",
        "fmi2SetRealInputDerivatives",
        "fmi2GetRealOutputDerivatives",
        "fmi2DoStep",
        "fmi2CancelStep",
        "fmi2GetStatus",
        "fmi2GetRealStatus",
        "fmi2GetIntegerStatus",
        "fmi2GetBooleanStatus",
        "fmi2GetStringStatus",
    ];
    assert_eq!(names.len(), 34);
    let model_exchange = [
        "fmi2EnterEventMode",
        "fmi2NewDiscreteStates",
        "fmi2EnterContinuousTimeMode",
        "fmi2CompletedIntegratorStep",
        "fmi2SetTime",
        "fmi2SetContinuousStates",
        "fmi2GetDerivatives",
        "fmi2GetEventIndicators",
        "fmi2GetContinuousStates",
        "fmi2GetNominalsOfContinuousStates",
    ];
    for n in names.iter().chain(&model_exchange) {
        assert!(
            unsafe { fmu.lib.get::<*const c_void>(n.as_bytes()) }.is_ok(),
            "{n} missing"
        );
    }
    let v = sym!(
        fmu,
        b"fmi2GetVersion",
        unsafe extern "C" fn() -> *const c_char
    );
    let p = sym!(
        fmu,
        b"fmi2GetTypesPlatform",
        unsafe extern "C" fn() -> *const c_char
    );
    unsafe {
        assert_eq!(CStr::from_ptr(v()).to_str().unwrap(), "2.0");
        assert_eq!(CStr::from_ptr(p()).to_str().unwrap(), "default");
    }
}

#[test]
fn whole_call_sequence_with_logging_and_status_queries() {
    let fmu = Fmu::load();
    let log = Log(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    let c = fmu.ready(&cb, &[("u", 0.8)]);
    // Mode switches are logged to logEvents with the instance name and our environment.
    let out = run(&fmu, c, 0.0, 1.0, 1e-2);
    let last = out.last().unwrap();
    assert_eq!(last[0], 0.3, "reached the extended stop");
    assert!(
        lines(&log)
            .iter()
            .any(|l| l.starts_with("servo [0] logEvents:") && l.contains("AtExtended")),
        "{:?}",
        lines(&log)
    );
    let real_status = sym!(
        fmu,
        b"fmi2GetRealStatus",
        unsafe extern "C" fn(Comp, c_int, *mut f64) -> Status
    );
    let bool_status = sym!(
        fmu,
        b"fmi2GetBooleanStatus",
        unsafe extern "C" fn(Comp, c_int, *mut c_int) -> Status
    );
    let (mut t, mut term) = (0.0, 7);
    unsafe {
        assert_eq!(real_status(c, 2, &mut t), OK);
        assert_eq!(bool_status(c, 3, &mut term), OK);
    }
    assert!((t - 1.0).abs() < 1e-12 && term == 0);
    assert_eq!(fmu.call0(b"fmi2Terminate", c), OK);
    // Reset returns to Instantiated with start values: the whole sequence runs again.
    assert_eq!(fmu.call0(b"fmi2Reset", c), OK);
    assert_eq!(fmu.setup(c, 1e-6, 10.0), OK);
    assert_eq!(fmu.call0(b"fmi2EnterInitializationMode", c), OK);
    let mut u = [0.0];
    assert_eq!(fmu.get_real(c, &[vr("u")], &mut u), OK);
    assert_eq!(u[0], 0.5, "start value after reset");
    assert_eq!(fmu.call0(b"fmi2ExitInitializationMode", c), OK);
    fmu.free(c);
    fmu.free(std::ptr::null_mut()); // harmless
}

#[test]
fn misuse_is_refused_with_a_message_and_the_instance_stays_usable() {
    let fmu = Fmu::load();
    let log = Log(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    // Wrong GUID, NULL callbacks.
    assert!(fmu
        .instantiate("x", "{00000000-0000-0000-0000-000000000000}", &cb)
        .is_null());
    assert!(lines(&log).last().unwrap().contains("GUID"));
    let inst = sym!(
        fmu,
        b"fmi2Instantiate",
        unsafe extern "C" fn(
            *const c_char,
            c_int,
            *const c_char,
            *const c_char,
            *const Callbacks,
            c_int,
            c_int,
        ) -> Comp
    );
    let g = CString::new(M::INSTANTIATION_TOKEN.as_str()).unwrap();
    assert!(unsafe {
        inst(
            c"x".as_ptr(),
            1,
            g.as_ptr(),
            std::ptr::null(),
            std::ptr::null(),
            0,
            0,
        )
    }
    .is_null());
    // A NULL logger is tolerated.
    let silent = Callbacks {
        logger: None,
        ..callbacks(&log)
    };
    let c0 = fmu.instantiate("quiet", M::INSTANTIATION_TOKEN.as_str(), &silent);
    assert!(!c0.is_null());
    assert_eq!(fmu.do_step(c0, 0.0, 1e-3), ERROR);
    fmu.free(c0);

    let c = fmu.instantiate("servo", M::INSTANTIATION_TOKEN.as_str(), &cb);
    // Illegal call order: a step before initialization.
    assert_eq!(fmu.do_step(c, 0.0, 1e-3), ERROR);
    assert!(lines(&log)
        .last()
        .unwrap()
        .contains("illegal call sequence"));
    // Bad values: NaN, out of range, unknown value reference, NULL array; nothing is applied.
    let before = {
        let mut v = [0.0];
        assert_eq!(fmu.setup(c, 1e-6, 10.0), OK);
        assert_eq!(fmu.call0(b"fmi2EnterInitializationMode", c), OK);
        fmu.get_real(c, &[vr("p_S")], &mut v);
        v[0]
    };
    assert_eq!(
        fmu.set_real(c, &[vr("u"), vr("p_S")], &[0.3, f64::NAN]),
        ERROR
    );
    assert!(lines(&log).last().unwrap().contains("p_S = NaN"));
    assert_eq!(fmu.set_real(c, &[vr("load.m")], &[-1.0]), ERROR);
    assert!(
        lines(&log)
            .last()
            .unwrap()
            .contains("load.m = -1 kg is below its minimum 0.001 kg"),
        "{:?}",
        lines(&log).last()
    );
    assert_eq!(fmu.set_real(c, &[9999], &[1.0]), ERROR);
    assert!(lines(&log).last().unwrap().contains("value reference 9999"));
    let f = sym!(
        fmu,
        b"fmi2SetReal",
        unsafe extern "C" fn(Comp, *const u32, usize, *const f64) -> Status
    );
    assert_eq!(
        unsafe { f(c, std::ptr::null(), 1, std::ptr::null()) },
        ERROR
    );
    let mut v = [0.0, 0.0];
    assert_eq!(fmu.get_real(c, &[vr("u"), vr("p_S")], &mut v), OK);
    assert_eq!(v, [0.5, before], "a refused call changed nothing");
    // A cross-parameter violation is refused at exit, and the instance can be corrected.
    assert_eq!(fmu.set_real(c, &[vr("valve.overlap_PA")], &[2e-3]), OK);
    assert_eq!(fmu.call0(b"fmi2ExitInitializationMode", c), ERROR);
    assert!(lines(&log)
        .last()
        .unwrap()
        .contains("valve.overlap_PA = 0.002 m must be smaller in magnitude than valve.x_max"));
    assert_eq!(fmu.set_real(c, &[vr("valve.overlap_PA")], &[1e-5]), OK);
    assert_eq!(fmu.call0(b"fmi2ExitInitializationMode", c), OK);
    // Outputs cannot be set; fixed parameters not after initialization.
    assert_eq!(fmu.set_real(c, &[vr("y")], &[0.1]), ERROR);
    assert_eq!(fmu.set_real(c, &[vr("load.m")], &[50.0]), ERROR);
    // Wrong communication point; float noise of a master's summed time is accepted.
    assert_eq!(fmu.do_step(c, 0.5, 1e-3), ERROR);
    assert_eq!(fmu.do_step(c, 0.0, -1e-3), ERROR);
    let mut t = 0.0;
    for _ in 0..60 {
        assert_eq!(fmu.do_step(c, t, 1.0 / 60.0 / 10.0), OK);
        t += 1.0 / 60.0 / 10.0;
    }
    assert_eq!(
        fmu.do_step(c, 0.1 * (1.0 + 1e-12), 1e-3),
        OK,
        "relative tolerance on t"
    );
    // Past the stop time given in fmi2SetupExperiment.
    assert_eq!(fmu.do_step(c, 0.101, 20.0), ERROR);
    // Unsupported features say so.
    let ds = sym!(
        fmu,
        b"fmi2GetDirectionalDerivative",
        unsafe extern "C" fn(
            Comp,
            *const u32,
            usize,
            *const u32,
            usize,
            *const f64,
            *mut f64,
        ) -> Status
    );
    assert_eq!(
        unsafe {
            ds(
                c,
                std::ptr::null(),
                0,
                std::ptr::null(),
                0,
                std::ptr::null(),
                std::ptr::null_mut(),
            )
        },
        ERROR
    );
    assert!(lines(&log)
        .last()
        .unwrap()
        .contains("providesDirectionalDerivative = false"));
    // Enumerations: readable; unknown VR refused; structural, so fixed after initialization.
    let gi = sym!(
        fmu,
        b"fmi2GetInteger",
        unsafe extern "C" fn(Comp, *const u32, usize, *mut c_int) -> Status
    );
    let si = sym!(
        fmu,
        b"fmi2SetInteger",
        unsafe extern "C" fn(Comp, *const u32, usize, *const c_int) -> Status
    );
    let mut iv = [0, 0];
    assert_eq!(unsafe { gi(c, [0u32, 1].as_ptr(), 2, iv.as_mut_ptr()) }, OK);
    assert_eq!(iv, [1, 1], "ideal_source, open_loop");
    assert_eq!(
        unsafe { gi(c, [99u32].as_ptr(), 1, iv.as_mut_ptr()) },
        ERROR
    );
    assert_eq!(unsafe { si(c, [0u32].as_ptr(), 1, [2].as_ptr()) }, ERROR);
    assert!(lines(&log)
        .last()
        .unwrap()
        .contains("supply.model (vr 0) cannot be set"));
    let dl = sym!(
        fmu,
        b"fmi2SetDebugLogging",
        unsafe extern "C" fn(Comp, c_int, usize, *const *const c_char) -> Status
    );
    assert_eq!(
        unsafe { dl(c, 1, 1, [c"noSuchCategory".as_ptr()].as_ptr()) },
        ERROR
    );
    assert_eq!(unsafe { dl(c, 1, 1, [c"logEvents".as_ptr()].as_ptr()) }, OK);
    // Still fully usable after all that.
    assert_eq!(fmu.do_step(c, 0.101, 1e-3), OK);
    fmu.free(c);
    // Calls on a NULL instance are errors, not crashes.
    assert_eq!(fmu.do_step(std::ptr::null_mut(), 0.0, 1e-3), ERROR);
    assert_ne!(DISCARD, OK);
}

#[test]
fn fmu_state_round_trips_through_bytes_into_another_instance_bit_identically() {
    let fmu = Fmu::load();
    let log = Log(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    let values = [("u", 0.7), ("F_ext", 2000.0)];
    let a = fmu.ready(&cb, &values);
    run(&fmu, a, 0.0, 0.5, 1e-3);
    let mut s: *mut c_void = std::ptr::null_mut();
    assert_eq!(fmu.get_state(a, &mut s), OK);
    let bytes = fmu.serialize(a, s);
    let expected = run(&fmu, a, 0.5, 1.0, 1e-3);

    // In-memory rollback on the same instance.
    assert_eq!(fmu.set_state(a, s), OK);
    assert_eq!(
        run(&fmu, a, 0.5, 1.0, 1e-3),
        expected,
        "rollback continues bit-identically"
    );
    // Through bytes into a fresh instance that has not even been initialized.
    let b = fmu.instantiate("other", M::INSTANTIATION_TOKEN.as_str(), &cb);
    let mut sb: *mut c_void = std::ptr::null_mut();
    assert_eq!(fmu.deserialize(b, &bytes, &mut sb), OK);
    assert_eq!(fmu.set_state(b, sb), OK);
    assert_eq!(
        run(&fmu, b, 0.5, 1.0, 1e-3),
        expected,
        "restored in another instance"
    );

    // Corrupt blobs are refused and leave the instance as it was.
    let mut bad: *mut c_void = std::ptr::null_mut();
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 0x10;
    assert_eq!(fmu.deserialize(b, &flipped, &mut bad), ERROR);
    assert!(lines(&log).last().unwrap().contains("checksum"));
    assert_eq!(
        fmu.deserialize(b, &bytes[..bytes.len() - 3], &mut bad),
        ERROR
    );
    let mut x = 0x2545F4914F6CDD1Du64;
    let random: Vec<u8> = (0..bytes.len())
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect();
    assert_eq!(fmu.deserialize(b, &random, &mut bad), ERROR);
    let mut other_version = bytes.clone();
    other_version[8] = 99;
    assert_eq!(fmu.deserialize(b, &other_version, &mut bad), ERROR);
    assert!(lines(&log).last().unwrap().contains("format version 99"));
    assert!(bad.is_null());
    assert_eq!(fmu.set_state(b, std::ptr::null_mut()), ERROR);
    // Foreign memory as large as a state handle and initialized, so that the refusal reads
    // defined bytes wherever the handle keeps its magic.
    let mut foreign = [x; 8];
    assert_eq!(
        fmu.set_state(b, foreign.as_mut_ptr() as *mut c_void),
        ERROR,
        "a foreign pointer"
    );
    assert_eq!(run(&fmu, b, 1.0, 1.01, 1e-3).len(), 10, "still usable");

    assert_eq!(fmu.free_state(a, &mut s), OK);
    assert!(s.is_null());
    assert_eq!(fmu.free_state(b, &mut sb), OK);
    fmu.free(a);
    fmu.free(b);
}

#[test]
fn instances_on_threads_match_sequential_runs_bit_for_bit() {
    let fmu = Fmu::load();
    let cases: Vec<f64> = (0..16).map(|i| -0.95 + 0.12 * i as f64).collect();
    let one = |u: f64| {
        let log = Log(Mutex::new(Vec::new()));
        let cb = callbacks(&log);
        let c = fmu.ready(&cb, &[("u", u)]);
        let r = run(&fmu, c, 0.0, 0.5, 1e-3);
        fmu.free(c);
        r
    };
    let sequential: Vec<_> = cases.iter().map(|&u| one(u)).collect();
    let parallel: Vec<_> = std::thread::scope(|s| {
        let hs: Vec<_> = cases.iter().map(|&u| s.spawn(move || one(u))).collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(sequential, parallel);
}

/// Resident set size [bytes] of this process.
fn rss_bytes() -> usize {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap();
    statm
        .split_whitespace()
        .nth(1)
        .unwrap()
        .parse::<usize>()
        .unwrap()
        * 4096
}

/// The memory soak measures the resident memory of the whole test process: the tests that
/// allocate much hold this lock, so as not to run beside it.
static QUIET: Mutex<()> = Mutex::new(());

fn quiet() -> std::sync::MutexGuard<'static, ()> {
    QUIET.lock().unwrap_or_else(|e| e.into_inner())
}

#[test]
fn a_million_steps_with_changing_inputs_keep_memory_flat() {
    let _quiet = quiet();
    let fmu = Fmu::load();
    let log = Log(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    let c = fmu.ready(&cb, &[("cylinder.y_start", 0.15)]);
    let (vrs, u) = (outputs(), [vr("u")]);
    let mut out = vec![0.0; vrs.len()];
    let h = 1e-5; // 10 s simulated: the stop time given in `ready`
    let mut rss_early = 0;
    for k in 0..1_000_000u32 {
        let t = k as f64 * h;
        let cmd = 0.3 * (2.0 * std::f64::consts::PI * t).sin();
        assert_eq!(fmu.set_real(c, &u, &[cmd]), OK);
        assert_eq!(fmu.do_step(c, t, h), OK, "step at {t}");
        assert_eq!(fmu.get_real(c, &vrs, &mut out), OK);
        assert!(out.iter().all(|v| v.is_finite()));
        if k == 100_000 {
            rss_early = rss_bytes();
        }
    }
    let growth = rss_bytes() as i64 - rss_early as i64;
    assert!(
        growth < 256 * 1024,
        "resident memory grew by {growth} bytes over 900,000 steps"
    );
    fmu.free(c);
}

#[test]
fn enumeration_values_are_checked_before_initialization() {
    let fmu = Fmu::load();
    let log = Log(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    let c = fmu.instantiate("servo", M::INSTANTIATION_TOKEN.as_str(), &cb);
    let si = sym!(
        fmu,
        b"fmi2SetInteger",
        unsafe extern "C" fn(Comp, *const u32, usize, *const c_int) -> Status
    );
    assert_eq!(unsafe { si(c, [0u32].as_ptr(), 1, [7].as_ptr()) }, ERROR);
    let last = lines(&log).last().unwrap().clone();
    assert!(
        last.contains("supply.model = 7 is not an item of SupplyModel: 1 = ideal_source, 2 = fixed_pump, 3 = compensated_pump"),
        "{last}"
    );
    assert_eq!(unsafe { si(c, [0u32, 1].as_ptr(), 2, [2, 3].as_ptr()) }, OK);
    fmu.free(c);
}

/// fmi2EventInfo as the master passes it.
#[repr(C)]
#[derive(Default, Debug)]
struct EventInfo {
    new_discrete_states_needed: c_int,
    terminate_simulation: c_int,
    nominals_changed: c_int,
    values_changed: c_int,
    next_event_time_defined: c_int,
    next_event_time: f64,
}

/// The model-exchange functions of the library.
struct Me {
    set_time: unsafe extern "C" fn(Comp, f64) -> Status,
    set_x: unsafe extern "C" fn(Comp, *const f64, usize) -> Status,
    get_x: unsafe extern "C" fn(Comp, *mut f64, usize) -> Status,
    get_dx: unsafe extern "C" fn(Comp, *mut f64, usize) -> Status,
    get_z: unsafe extern "C" fn(Comp, *mut f64, usize) -> Status,
    nominals: unsafe extern "C" fn(Comp, *mut f64, usize) -> Status,
    new_discrete: unsafe extern "C" fn(Comp, *mut EventInfo) -> Status,
    completed: unsafe extern "C" fn(Comp, c_int, *mut c_int, *mut c_int) -> Status,
    #[allow(clippy::type_complexity)]
    directional: unsafe extern "C" fn(
        Comp,
        *const u32,
        usize,
        *const u32,
        usize,
        *const f64,
        *mut f64,
    ) -> Status,
}

impl Me {
    fn load(fmu: &Fmu) -> Me {
        Me {
            set_time: sym!(
                fmu,
                b"fmi2SetTime",
                unsafe extern "C" fn(Comp, f64) -> Status
            ),
            set_x: sym!(
                fmu,
                b"fmi2SetContinuousStates",
                unsafe extern "C" fn(Comp, *const f64, usize) -> Status
            ),
            get_x: sym!(
                fmu,
                b"fmi2GetContinuousStates",
                unsafe extern "C" fn(Comp, *mut f64, usize) -> Status
            ),
            get_dx: sym!(
                fmu,
                b"fmi2GetDerivatives",
                unsafe extern "C" fn(Comp, *mut f64, usize) -> Status
            ),
            get_z: sym!(
                fmu,
                b"fmi2GetEventIndicators",
                unsafe extern "C" fn(Comp, *mut f64, usize) -> Status
            ),
            nominals: sym!(
                fmu,
                b"fmi2GetNominalsOfContinuousStates",
                unsafe extern "C" fn(Comp, *mut f64, usize) -> Status
            ),
            new_discrete: sym!(
                fmu,
                b"fmi2NewDiscreteStates",
                unsafe extern "C" fn(Comp, *mut EventInfo) -> Status
            ),
            completed: sym!(
                fmu,
                b"fmi2CompletedIntegratorStep",
                unsafe extern "C" fn(Comp, c_int, *mut c_int, *mut c_int) -> Status
            ),
            directional: sym!(
                fmu,
                b"fmi2GetDirectionalDerivative",
                unsafe extern "C" fn(
                    Comp,
                    *const u32,
                    usize,
                    *const u32,
                    usize,
                    *const f64,
                    *mut f64,
                ) -> Status
            ),
        }
    }
}

#[test]
fn model_exchange_misuse_is_refused_with_a_message_and_changes_nothing() {
    let fmu = Fmu::load();
    let me = Me::load(&fmu);
    let log = Log(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    let last = || lines(&log).last().cloned().unwrap_or_default();
    let (nx, nz) = (M::STATES.len(), M::EVENT_INDICATORS.len());
    let (mut x, mut dx, mut z) = (vec![0.0; nx], vec![0.0; nx], vec![0.0; nz]);
    assert!(fmu
        .instantiate_as("me", M::INSTANTIATION_TOKEN.as_str(), &cb, 2)
        .is_null());
    assert!(last().contains("fmuType 2 is neither"), "{}", last());
    let c = fmu.instantiate_as("me", M::INSTANTIATION_TOKEN.as_str(), &cb, 0);
    assert!(!c.is_null());
    let si = sym!(
        fmu,
        b"fmi2SetInteger",
        unsafe extern "C" fn(Comp, *const u32, usize, *const c_int) -> Status
    );
    let real_status = sym!(
        fmu,
        b"fmi2GetRealStatus",
        unsafe extern "C" fn(Comp, c_int, *mut f64) -> Status
    );
    unsafe {
        // Instantiated: only the nominals (those of the model description) are available.
        assert_eq!((me.set_time)(c, 0.0), ERROR);
        assert!(
            last().contains("fmi2SetTime: illegal call sequence"),
            "{}",
            last()
        );
        assert_eq!((me.get_dx)(c, dx.as_mut_ptr(), nx), ERROR);
        assert_eq!((me.nominals)(c, x.as_mut_ptr(), nx), OK);
        let xml: Vec<f64> = M::STATES.iter().map(|s| s.nominal).collect();
        assert_eq!(x, xml);
        // A co-simulation function on a model-exchange instance.
        assert_eq!(fmu.do_step(c, 0.0, 1e-3), ERROR);
        assert!(last().contains("fmi2DoStep: illegal call: a CoSimulation function, and this instance was instantiated for ModelExchange"), "{}", last());

        assert_eq!(fmu.setup(c, 1e-6, 10.0), OK);
        assert_eq!(fmu.call0(b"fmi2EnterInitializationMode", c), OK);
        // Initialization mode: the states of the start values.
        assert_eq!((me.get_x)(c, x.as_mut_ptr(), nx), OK);
        assert_eq!(x[4], 0.1, "piston.y = cylinder.y_start");
        assert_eq!(fmu.call0(b"fmi2ExitInitializationMode", c), OK);

        // Event mode: no states from the master, a NULL event info refused.
        assert_eq!((me.set_x)(c, x.as_ptr(), nx), ERROR);
        assert!(
            last().contains(
                "fmi2SetContinuousStates: illegal call sequence: not allowed in state EventMode"
            ),
            "{}",
            last()
        );
        assert_eq!((me.new_discrete)(c, std::ptr::null_mut()), ERROR);
        assert!(last().contains("fmi2EventInfo is NULL"), "{}", last());
        let mut info = EventInfo::default();
        assert_eq!((me.new_discrete)(c, &mut info), OK);
        assert_eq!(info.new_discrete_states_needed, 0);
        assert_eq!(info.next_event_time_defined, 0);
        assert_eq!(fmu.call0(b"fmi2EnterContinuousTimeMode", c), OK);
        assert_eq!((me.new_discrete)(c, &mut info), ERROR);
        assert_eq!(fmu.call0(b"fmi2EnterContinuousTimeMode", c), ERROR);

        // Wrong sizes and NULL arrays.
        assert_eq!((me.get_dx)(c, dx.as_mut_ptr(), 3), ERROR);
        assert!(
            last().contains("fmi2GetDerivatives: nx = 3 does not match this model's 31"),
            "{}",
            last()
        );
        assert_eq!((me.get_dx)(c, std::ptr::null_mut(), nx), ERROR);
        assert!(
            last().contains("fmi2GetDerivatives: derivatives with nx > 0 is NULL"),
            "{}",
            last()
        );
        assert_eq!((me.get_z)(c, z.as_mut_ptr(), nz - 1), ERROR);
        assert!(
            last().contains(&format!("ni = {} does not match this model's {nz}", nz - 1)),
            "{}",
            last()
        );
        assert_eq!((me.set_x)(c, std::ptr::null(), nx), ERROR);
        assert_eq!((me.set_x)(c, x.as_ptr(), nx + 1), ERROR);
        assert_eq!((me.get_x)(c, x.as_mut_ptr(), 0), ERROR);
        assert_eq!((me.nominals)(c, std::ptr::null_mut(), nx), ERROR);
        assert_eq!((me.get_z)(c, z.as_mut_ptr(), nz), OK);
        assert!(z.iter().all(|v| v.is_finite()));

        // A NaN state is refused, naming it, and nothing is taken.
        assert_eq!((me.get_x)(c, x.as_mut_ptr(), nx), OK);
        let mut bad = x.clone();
        (bad[1], bad[5]) = (0.5, f64::NAN);
        assert_eq!((me.set_x)(c, bad.as_ptr(), nx), ERROR);
        assert!(
            last().contains("refused piston.v = NaN (x[5]) is not finite; nothing was set"),
            "{}",
            last()
        );
        let mut after = vec![0.0; nx];
        assert_eq!((me.get_x)(c, after.as_mut_ptr(), nx), OK);
        assert_eq!(after, x);
        assert_eq!((me.set_time)(c, f64::INFINITY), ERROR);
        assert!(
            last().contains(
                "fmi2SetTime: time = inf s must be finite and not before startTime = 0 s"
            ),
            "{}",
            last()
        );

        // States are set through fmi2SetContinuousStates, not fmi2SetReal; parameters are
        // fixed; continuous inputs may change in continuous time.
        let state_vr = M::STATES[4].vr;
        assert_eq!(fmu.set_real(c, &[state_vr], &[0.2]), ERROR);
        assert!(
            last().contains("piston.y (vr 83) cannot be set: it is a calculated state"),
            "{}",
            last()
        );
        assert_eq!(fmu.set_real(c, &[vr("load.m")], &[50.0]), ERROR);
        assert_eq!(fmu.set_real(c, &[vr("u")], &[0.4]), OK);
        assert_eq!(si(c, [0u32].as_ptr(), 1, [1].as_ptr()), ERROR);
        assert!(
            last().contains(
                "fmi2SetInteger: illegal call sequence: not allowed in state ContinuousTimeMode"
            ),
            "{}",
            last()
        );

        // Directional derivatives: unknowns are derivatives or outputs, knowns states or inputs.
        let der_y = M::STATES[4].der_vr;
        let (mut out, one) = ([0.0], [1.0]);
        let d = me.directional;
        assert_eq!(
            d(
                c,
                [vr("u")].as_ptr(),
                1,
                [state_vr].as_ptr(),
                1,
                one.as_ptr(),
                out.as_mut_ptr()
            ),
            ERROR
        );
        assert!(
            last()
                .contains("unknown value reference 0 is neither a state derivative nor an output"),
            "{}",
            last()
        );
        assert_eq!(
            d(
                c,
                [der_y].as_ptr(),
                1,
                [vr("y")].as_ptr(),
                1,
                one.as_ptr(),
                out.as_mut_ptr()
            ),
            ERROR
        );
        assert!(
            last().contains("known value reference 4 is neither a continuous state nor an input"),
            "{}",
            last()
        );
        assert_eq!(
            d(
                c,
                [der_y].as_ptr(),
                1,
                [state_vr].as_ptr(),
                1,
                [f64::NAN].as_ptr(),
                out.as_mut_ptr()
            ),
            ERROR
        );
        assert_eq!(
            d(
                c,
                [der_y].as_ptr(),
                1,
                [state_vr].as_ptr(),
                1,
                std::ptr::null(),
                out.as_mut_ptr()
            ),
            ERROR
        );
        assert!(
            last().contains("dvKnown with nKnown > 0 is NULL"),
            "{}",
            last()
        );
        // d(der(piston.y))/d(piston.v) = 1.
        let v_vr = M::STATES[5].vr;
        assert_eq!(
            d(
                c,
                [der_y].as_ptr(),
                1,
                [v_vr].as_ptr(),
                1,
                one.as_ptr(),
                out.as_mut_ptr()
            ),
            OK
        );
        assert!((out[0] - 1.0).abs() < 1e-9, "{out:?}");

        let (mut enter, mut stop) = (7, 7);
        assert_eq!((me.completed)(c, 1, std::ptr::null_mut(), &mut stop), ERROR);
        assert_eq!((me.completed)(c, 1, &mut enter, &mut stop), OK);
        assert_eq!((enter, stop), (0, 0));
        // Co-simulation status queries are not for model exchange.
        let mut t = 0.0;
        assert_eq!(real_status(c, 2, &mut t), ERROR);

        // Terminated: results can still be read, not advanced.
        assert_eq!(fmu.call0(b"fmi2Terminate", c), OK);
        assert_eq!((me.get_dx)(c, dx.as_mut_ptr(), nx), OK);
        assert!(dx.iter().all(|v| v.is_finite()));
        assert_eq!((me.set_time)(c, 0.1), ERROR);
        assert_eq!(fmu.call0(b"fmi2Reset", c), OK);
        assert_eq!((me.get_dx)(c, dx.as_mut_ptr(), nx), ERROR);
    }
    fmu.free(c);

    // Model-exchange functions on a co-simulation instance.
    let cs = fmu.ready(&cb, &[]);
    unsafe {
        assert_eq!((me.set_time)(cs, 0.0), ERROR);
        assert!(last().contains("fmi2SetTime: illegal call: a ModelExchange function, and this instance was instantiated for CoSimulation"), "{}", last());
        assert_eq!((me.get_dx)(cs, dx.as_mut_ptr(), nx), ERROR);
    }
    // NULL component.
    assert_eq!(
        unsafe { (me.get_dx)(std::ptr::null_mut(), dx.as_mut_ptr(), nx) },
        ERROR
    );
    fmu.free(cs);
}

/// Forward Euler through the C ABI as a simple master would run it, with event handling at
/// each sign change of an indicator.
#[test]
fn model_exchange_euler_through_the_c_abi_reaches_the_stop_like_co_simulation() {
    let fmu = Fmu::load();
    let me = Me::load(&fmu);
    let log = Log(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    let (nx, nz) = (M::STATES.len(), M::EVENT_INDICATORS.len());
    let c = fmu.instantiate_as("me", M::INSTANTIATION_TOKEN.as_str(), &cb, 0);
    assert_eq!(fmu.setup(c, 1e-6, 2.0), OK);
    assert_eq!(fmu.call0(b"fmi2EnterInitializationMode", c), OK);
    assert_eq!(fmu.call0(b"fmi2ExitInitializationMode", c), OK);
    let mut info = EventInfo::default();
    let (mut x, mut dx, mut z, mut z_prev) =
        (vec![0.0; nx], vec![0.0; nx], vec![0.0; nz], vec![0.0; nz]);
    let (h, t_end) = (2e-5, 1.1);
    let (mut t, mut events, mut impact) = (0.0, 0, None);
    unsafe {
        assert_eq!((me.new_discrete)(c, &mut info), OK);
        assert_eq!(fmu.call0(b"fmi2EnterContinuousTimeMode", c), OK);
        assert_eq!((me.get_z)(c, z_prev.as_mut_ptr(), nz), OK);
        while t < t_end - 1e-12 {
            assert_eq!((me.get_x)(c, x.as_mut_ptr(), nx), OK);
            assert_eq!((me.get_dx)(c, dx.as_mut_ptr(), nx), OK);
            for (xi, di) in x.iter_mut().zip(&dx) {
                *xi += h * di;
            }
            t += h;
            assert_eq!((me.set_time)(c, t), OK);
            assert_eq!((me.set_x)(c, x.as_ptr(), nx), OK);
            assert_eq!((me.get_z)(c, z.as_mut_ptr(), nz), OK);
            let crossed = z.iter().zip(&z_prev).any(|(a, b)| (a > &0.0) != (b > &0.0));
            if crossed {
                events += 1;
                assert_eq!(fmu.call0(b"fmi2EnterEventMode", c), OK);
                assert_eq!((me.new_discrete)(c, &mut info), OK);
                assert_eq!(info.new_discrete_states_needed, 0, "one call settles");
                assert_eq!(fmu.call0(b"fmi2EnterContinuousTimeMode", c), OK);
                assert_eq!((me.get_z)(c, z.as_mut_ptr(), nz), OK);
                let mut y = [0.0];
                assert_eq!(fmu.get_real(c, &[vr("y")], &mut y), OK);
                if y[0] == 0.3 && impact.is_none() {
                    impact = Some(t);
                    assert_eq!(info.values_changed, 1, "the stop projects y and v");
                }
            }
            z_prev.copy_from_slice(&z);
        }
    }
    let mut yv = [0.0; 2];
    assert_eq!(fmu.get_real(c, &[vr("y"), vr("v")], &mut yv), OK);
    assert_eq!(yv, [0.3, 0.0], "held at the extended stop");
    // The co-simulation run of the same experiment hits the stop at 1.0236454 s.
    let impact = impact.expect("reached the stop");
    assert!((impact - 1.023645).abs() < 2e-5, "impact at {impact} s");
    assert!((3..40).contains(&events), "{events} events");
    fmu.free(c);
}

/// fmi2Instantiate for co-simulation with the given loggingOn and GUID.
fn instantiate_logging(fmu: &Fmu, guid: &str, cb: &Callbacks, logging_on: c_int) -> Comp {
    let f = sym!(
        fmu,
        b"fmi2Instantiate",
        unsafe extern "C" fn(
            *const c_char,
            c_int,
            *const c_char,
            *const c_char,
            *const Callbacks,
            c_int,
            c_int,
        ) -> Comp
    );
    let g = CString::new(guid).unwrap();
    // SAFETY: valid C strings and callbacks that outlive the instance.
    let c = unsafe {
        f(
            c"servo".as_ptr(),
            1,
            g.as_ptr(),
            std::ptr::null(),
            cb,
            0,
            logging_on,
        )
    };
    assert!(!c.is_null());
    c
}

/// fmi2SetupExperiment(toleranceDefined, 1e-6, startTime 0, stopTimeDefined = false), then
/// initialization with the start values.
fn initialize_without_stop_time(fmu: &Fmu, c: Comp) {
    let setup = sym!(
        fmu,
        b"fmi2SetupExperiment",
        unsafe extern "C" fn(Comp, c_int, f64, f64, c_int, f64) -> Status
    );
    assert_eq!(unsafe { setup(c, 1, 1e-6, 0.0, 0, 0.0) }, OK);
    assert_eq!(fmu.call0(b"fmi2EnterInitializationMode", c), OK);
    assert_eq!(fmu.call0(b"fmi2ExitInitializationMode", c), OK);
}

fn last_successful_time(fmu: &Fmu, c: Comp) -> f64 {
    let f = sym!(
        fmu,
        b"fmi2GetRealStatus",
        unsafe extern "C" fn(Comp, c_int, *mut f64) -> Status
    );
    let mut t = f64::NAN;
    assert_eq!(unsafe { f(c, 2, &mut t) }, OK);
    t
}

fn terminated(fmu: &Fmu, c: Comp) -> bool {
    let f = sym!(
        fmu,
        b"fmi2GetBooleanStatus",
        unsafe extern "C" fn(Comp, c_int, *mut c_int) -> Status
    );
    let mut v = 7;
    assert_eq!(unsafe { f(c, 3, &mut v) }, OK);
    v != 0
}

#[test]
fn a_do_step_of_up_to_1e12_s_is_ok_at_rest_and_a_discard_at_the_work_bound_otherwise() {
    let _quiet = quiet();
    use servo_cylinder::fmi2::instance::DO_STEP_WORK_BOUND;
    let fmu = Fmu::load();
    let pilot = M::variants()
        .iter()
        .find(|v| v.decl.model_name == "ServoCylinder_PilotOperated")
        .expect("the pilot-operated variant")
        .token;
    for h in [1e4, 1e6, 1e12] {
        // The default experiment rests at the extended stop from about 1.1 s on: the rest of
        // the step is free, and the outputs are those of the rest.
        let log = Log(Mutex::new(Vec::new()));
        let cb = callbacks(&log);
        let c = instantiate_logging(&fmu, M::INSTANTIATION_TOKEN, &cb, 1);
        initialize_without_stop_time(&fmu, c);
        assert_eq!(fmu.do_step(c, 0.0, h), OK, "h = {h} s: {:?}", lines(&log));
        assert_eq!(last_successful_time(&fmu, c), h);
        let mut yv = [0.0; 2];
        assert_eq!(fmu.get_real(c, &[vr("y"), vr("v")], &mut yv), OK);
        assert_eq!(yv, [0.3, 0.0], "h = {h} s: held at the extended stop");
        // A short step goes on from there.
        assert_eq!(fmu.do_step(c, h, 1e-3), OK);
        fmu.free(c);

        // The switching PWM drive of the pilot stage never rests: the step stops at the work
        // bound, says where, and the master goes on from there in shorter steps.
        let log = Log(Mutex::new(Vec::new()));
        let cb = callbacks(&log);
        let c = instantiate_logging(&fmu, &pilot, &cb, 1);
        initialize_without_stop_time(&fmu, c);
        assert_eq!(fmu.do_step(c, 0.0, h), DISCARD, "h = {h} s");
        let reached = last_successful_time(&fmu, c);
        assert!(
            reached > 0.0 && reached < 1.0,
            "h = {h} s: reached {reached} s"
        );
        assert!(
            !terminated(&fmu, c),
            "a step at the work bound does not terminate"
        );
        let last = lines(&log).last().cloned().unwrap_or_default();
        assert!(
            last.contains("[2] logStatusDiscard")
                && last.contains(&format!("{DO_STEP_WORK_BOUND} internal step attempts"))
                && last.contains(&format!("stopped at {reached} s")),
            "{last}"
        );
        for k in 0..3 {
            let t = reached + k as f64 * 1e-3;
            assert_eq!(fmu.do_step(c, t, 1e-3), OK, "step from {t} s");
        }
        assert_eq!(last_successful_time(&fmu, c), reached + 3e-3);
        fmu.free(c);
    }
}

/// What each test of the logging matrix sends: fmi2SetDebugLogging(on, categories).
type LoggingCall = (bool, &'static [&'static str]);

/// The categories the FMU declares, as the logging rules treat them: `logAll` (or none named)
/// stands for all; the others for themselves.
fn enabled_after(logging_on: bool, calls: &[LoggingCall]) -> [bool; 3] {
    // [logEvents, logStatusError, logStatusDiscard]; errors and discards are on from the start.
    let mut on = [logging_on, true, true];
    let names = ["logEvents", "logStatusError", "logStatusDiscard"];
    for &(enable, cats) in calls {
        for (k, name) in names.iter().enumerate() {
            if cats.is_empty() || cats.contains(&"logAll") || cats.contains(name) {
                on[k] = enable;
            }
        }
    }
    on
}

/// Which of logEvents, logStatusError and logStatusDiscard reach the logger of an instance
/// after `calls`: an illegal call, a step through the end-stop impact, an unprovided status.
fn delivered_after(fmu: &Fmu, logging_on: bool, calls: &[LoggingCall]) -> [bool; 3] {
    let dl = sym!(
        fmu,
        b"fmi2SetDebugLogging",
        unsafe extern "C" fn(Comp, c_int, usize, *const *const c_char) -> Status
    );
    let int_status = sym!(
        fmu,
        b"fmi2GetIntegerStatus",
        unsafe extern "C" fn(Comp, c_int, *mut c_int) -> Status
    );
    let log = Log(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    let c = instantiate_logging(fmu, M::INSTANTIATION_TOKEN, &cb, logging_on as c_int);
    for &(on, cats) in calls {
        let names: Vec<CString> = cats.iter().map(|n| CString::new(*n).unwrap()).collect();
        let ptrs: Vec<*const c_char> = names.iter().map(|n| n.as_ptr()).collect();
        let p = if ptrs.is_empty() {
            std::ptr::null()
        } else {
            ptrs.as_ptr()
        };
        assert_eq!(unsafe { dl(c, on as c_int, ptrs.len(), p) }, OK);
    }
    assert_eq!(fmu.call0(b"fmi2ExitInitializationMode", c), ERROR);
    initialize_without_stop_time(fmu, c);
    assert_eq!(fmu.do_step(c, 0.0, 2.0), OK);
    let mut v = 0;
    assert_eq!(unsafe { int_status(c, 0, &mut v) }, DISCARD);
    fmu.free(c);
    let seen = |cat: &str| {
        lines(&log)
            .iter()
            .any(|l| l.contains(&format!("] {cat}: ")))
    };
    [
        seen("logEvents"),
        seen("logStatusError"),
        seen("logStatusDiscard"),
    ]
}

#[test]
fn log_all_brings_back_error_messages_of_a_disabled_category() {
    let _quiet = quiet();
    let fmu = Fmu::load();
    let log = Log(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    let c = instantiate_logging(&fmu, M::INSTANTIATION_TOKEN, &cb, 1);
    let dl = sym!(
        fmu,
        b"fmi2SetDebugLogging",
        unsafe extern "C" fn(Comp, c_int, usize, *const *const c_char) -> Status
    );
    assert_eq!(
        unsafe { dl(c, 0, 1, [c"logStatusError".as_ptr()].as_ptr()) },
        OK
    );
    assert_eq!(fmu.call0(b"fmi2ExitInitializationMode", c), ERROR);
    assert!(lines(&log).is_empty(), "{:?}", lines(&log));
    assert_eq!(unsafe { dl(c, 1, 1, [c"logAll".as_ptr()].as_ptr()) }, OK);
    assert_eq!(fmu.call0(b"fmi2ExitInitializationMode", c), ERROR);
    assert!(
        lines(&log).last().is_some_and(|l| l.contains(
            "[3] logStatusError: fmi2ExitInitializationMode: illegal call sequence: not allowed in state Instantiated"
        )),
        "{:?}",
        lines(&log)
    );
    // A call naming an unknown category is refused whole: errors stay on.
    assert_eq!(
        unsafe {
            dl(
                c,
                0,
                2,
                [c"logStatusError".as_ptr(), c"noSuchCategory".as_ptr()].as_ptr(),
            )
        },
        ERROR
    );
    assert!(lines(&log)
        .last()
        .unwrap()
        .contains("unknown log category \"noSuchCategory\""));
    assert_eq!(fmu.call0(b"fmi2ExitInitializationMode", c), ERROR);
    assert!(lines(&log)
        .last()
        .unwrap()
        .contains("illegal call sequence"));
    fmu.free(c);
}

#[test]
fn log_categories_follow_every_sequence_of_enable_and_disable_calls() {
    let _quiet = quiet();
    let fmu = Fmu::load();
    let calls: [LoggingCall; 12] = [
        (true, &[]),
        (false, &[]),
        (true, &["logAll"]),
        (false, &["logAll"]),
        (true, &["logEvents"]),
        (false, &["logEvents"]),
        (true, &["logStatusError"]),
        (false, &["logStatusError"]),
        (true, &["logStatusDiscard"]),
        (false, &["logStatusDiscard"]),
        (true, &["logStatusError", "logStatusDiscard"]),
        (false, &["logEvents", "logStatusDiscard"]),
    ];
    let mut sequences: Vec<Vec<LoggingCall>> = vec![vec![]];
    sequences.extend(calls.iter().map(|&a| vec![a]));
    for &a in &calls {
        sequences.extend(calls.iter().map(|&b| vec![a, b]));
    }
    let mut seen_each = [[false; 2]; 3];
    for logging_on in [false, true] {
        for seq in &sequences {
            let expected = enabled_after(logging_on, seq);
            let got = delivered_after(&fmu, logging_on, seq);
            assert_eq!(
                got, expected,
                "loggingOn = {logging_on}, fmi2SetDebugLogging calls {seq:?}: [logEvents, logStatusError, logStatusDiscard]"
            );
            for (k, &g) in got.iter().enumerate() {
                seen_each[k][g as usize] = true;
            }
        }
    }
    // Every category was both delivered and withheld somewhere in the matrix.
    assert_eq!(seen_each, [[true; 2]; 3]);
}

#[test]
fn a_co_simulation_state_resumes_in_model_exchange_in_a_mode_it_can_continue_from_and_back() {
    let _quiet = quiet();
    let fmu = Fmu::load();
    let me = Me::load(&fmu);
    let nx = M::STATES.len();
    let log = Log(Mutex::new(Vec::new()));
    let cb = callbacks(&log);
    let probe = [vr("y"), vr("v"), vr("p_A"), vr("p_B"), vr("x_v")];

    // A co-simulation state past the end-stop impact, as bytes.
    let cs = fmu.ready(&cb, &[]);
    run(&fmu, cs, 0.0, 1.1, 1e-2);
    let mut cs_out = [0.0; 5];
    assert_eq!(fmu.get_real(cs, &probe, &mut cs_out), OK);
    let mut s = std::ptr::null_mut();
    assert_eq!(fmu.get_state(cs, &mut s), OK);
    let cs_bytes = fmu.serialize(cs, s);
    assert_eq!(fmu.free_state(cs, &mut s), OK);

    // Into a model-exchange instance in Continuous-Time Mode: it stays there and integrates on.
    let m = fmu.instantiate_as("me", M::INSTANTIATION_TOKEN, &cb, 0);
    assert_eq!(fmu.setup(m, 1e-6, 10.0), OK);
    assert_eq!(fmu.call0(b"fmi2EnterInitializationMode", m), OK);
    assert_eq!(fmu.call0(b"fmi2ExitInitializationMode", m), OK);
    let mut info = EventInfo::default();
    assert_eq!(unsafe { (me.new_discrete)(m, &mut info) }, OK);
    assert_eq!(fmu.call0(b"fmi2EnterContinuousTimeMode", m), OK);
    let mut s = std::ptr::null_mut();
    assert_eq!(fmu.deserialize(m, &cs_bytes, &mut s), OK);
    assert_eq!(fmu.set_state(m, s), OK);
    assert_eq!(fmu.free_state(m, &mut s), OK);
    let mut me_out = [0.0; 5];
    assert_eq!(fmu.get_real(m, &probe, &mut me_out), OK);
    assert_eq!(me_out, cs_out, "the same point");
    let (mut x, mut dx) = (vec![0.0; nx], vec![0.0; nx]);
    unsafe {
        assert_eq!((me.get_x)(m, x.as_mut_ptr(), nx), OK);
        assert_eq!((me.get_dx)(m, dx.as_mut_ptr(), nx), OK);
        for (xi, di) in x.iter_mut().zip(&dx) {
            *xi += 1e-5 * di;
        }
        assert_eq!((me.set_time)(m, 1.1 + 1e-5), OK);
        assert_eq!((me.set_x)(m, x.as_ptr(), nx), OK, "{:?}", lines(&log));
    }
    let mut y = [0.0];
    assert_eq!(fmu.get_real(m, &[vr("y")], &mut y), OK);
    assert_eq!(y[0], 0.3, "still at the stop");

    // A fresh model-exchange instance has no mode of its own yet: the state resumes in Event
    // Mode, from which the master enters Continuous-Time Mode.
    let fresh = fmu.instantiate_as("fresh", M::INSTANTIATION_TOKEN, &cb, 0);
    let mut s = std::ptr::null_mut();
    assert_eq!(fmu.deserialize(fresh, &cs_bytes, &mut s), OK);
    assert_eq!(fmu.set_state(fresh, s), OK);
    assert_eq!(fmu.free_state(fresh, &mut s), OK);
    assert_eq!(unsafe { (me.set_x)(fresh, x.as_ptr(), nx) }, ERROR);
    assert!(lines(&log)
        .last()
        .unwrap()
        .contains("not allowed in state EventMode"));
    assert_eq!(fmu.call0(b"fmi2EnterContinuousTimeMode", fresh), OK);
    assert_eq!(unsafe { (me.set_x)(fresh, x.as_ptr(), nx) }, OK);
    fmu.free(fresh);

    // Back: the model-exchange state, at 1.1 + 1e-5 s in Continuous-Time Mode, resumes in a
    // co-simulation instance at a completed step there.
    let mut s = std::ptr::null_mut();
    assert_eq!(fmu.get_state(m, &mut s), OK);
    let me_bytes = fmu.serialize(m, s);
    assert_eq!(fmu.free_state(m, &mut s), OK);
    let mut me_now = [0.0; 5];
    assert_eq!(fmu.get_real(m, &probe, &mut me_now), OK);
    let mut s = std::ptr::null_mut();
    assert_eq!(fmu.deserialize(cs, &me_bytes, &mut s), OK);
    assert_eq!(fmu.set_state(cs, s), OK);
    assert_eq!(fmu.free_state(cs, &mut s), OK);
    assert_eq!(last_successful_time(&fmu, cs), 1.1 + 1e-5);
    let mut back = [0.0; 5];
    assert_eq!(fmu.get_real(cs, &probe, &mut back), OK);
    assert_eq!(back, me_now, "the same point");
    assert_eq!(fmu.do_step(cs, 1.1 + 1e-5, 1e-3), OK);
    assert_eq!(fmu.get_real(cs, &[vr("y")], &mut y), OK);
    assert_eq!(y[0], 0.3, "still at the stop");
    fmu.free(m);
    fmu.free(cs);
}
