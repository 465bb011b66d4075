//! Benchmark harness of the ServoCylinder FMU (bench/run.sh drives it; see bench/README.md).
//!
//! Three ways into the same code:
//! * `--lib PATH`: the built `libservo_cylinder.so`, dlopen'ed with libloading and driven
//!   through its exported fmi2* functions, as a master does (the timed path);
//! * `--rlib`: the crate linked as an rlib, driven through `Instance<ExportedModel>` (the
//!   code behind the C ABI), to read the solver's `Stats` after the run;
//! * `alloc`: the rlib's own `extern "C" fn fmi2*` (the exact C-ABI bodies, linked
//!   statically) under a counting global allocator (a dlopen'ed .so allocates through its own
//!   std, which this allocator cannot see).
//!
//! Output: one JSON object per line on stdout; trajectories (y at every communication point,
//! t = 0 first) as raw little-endian f64 files.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::{c_char, c_int, c_uint, c_void, CString};
use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering::Relaxed};
use std::sync::{Barrier, Mutex};
use std::time::Instant;

use servo_cylinder::fmi2::ffi::{self, CallbackFunctions};
use servo_cylinder::fmi2::instance::Instance;
use servo_cylinder::fmi2::{Interface, Model, Status};
use servo_cylinder::model::{variables, InputTrack, Inputs, N_STATES};
use servo_cylinder::solver::HybridSystem;
use servo_cylinder::ExportedModel as M;

// ------------------------------------------------------------------ counting allocator

struct Counting;

static COUNT_ON: AtomicBool = AtomicBool::new(false);
static BACKTRACE_ON: AtomicBool = AtomicBool::new(false);
/// Which FMI call is running: 0 other, 1 DoStep, 2 GetReal, 3 SetReal.
static CALL: AtomicU8 = AtomicU8::new(0);
static ALLOCS: [AtomicU64; 4] = [const { AtomicU64::new(0) }; 4];
static BYTES: [AtomicU64; 4] = [const { AtomicU64::new(0) }; 4];
static TRACES: Mutex<Vec<(String, u64)>> = Mutex::new(Vec::new());

thread_local! {
    static IN_TRACE: Cell<bool> = const { Cell::new(false) };
}

impl Counting {
    fn note(&self, size: usize) {
        if !COUNT_ON.load(Relaxed) || IN_TRACE.try_with(|f| f.get()).unwrap_or(true) {
            return;
        }
        let c = CALL.load(Relaxed) as usize;
        ALLOCS[c].fetch_add(1, Relaxed);
        BYTES[c].fetch_add(size as u64, Relaxed);
        if BACKTRACE_ON.load(Relaxed) && c != 0 {
            IN_TRACE.with(|f| f.set(true));
            let bt = std::backtrace::Backtrace::force_capture().to_string();
            let mut traces = TRACES.lock().unwrap();
            if let Some(i) = traces.iter().position(|(t, _)| *t == bt) {
                traces[i].1 += 1;
            } else if traces.len() < 20 {
                traces.push((bt, 1));
            }
            drop(traces);
            IN_TRACE.with(|f| f.set(false));
        }
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        self.note(l.size());
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        self.note(l.size());
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        self.note(new);
        unsafe { System.realloc(p, l, new) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

// ------------------------------------------------------------------ the FMI C ABI

type Comp = *mut c_void;
type FInstantiate = unsafe extern "C" fn(
    *const c_char,
    c_int,
    *const c_char,
    *const c_char,
    *const CallbackFunctions,
    c_int,
    c_int,
) -> Comp;
type FFree = unsafe extern "C" fn(Comp);
type FSetup = unsafe extern "C" fn(Comp, c_int, f64, f64, c_int, f64) -> c_int;
type FMode = unsafe extern "C" fn(Comp) -> c_int;
type FDoStep = unsafe extern "C" fn(Comp, f64, f64, c_int) -> c_int;
type FGetReal = unsafe extern "C" fn(Comp, *const c_uint, usize, *mut f64) -> c_int;
type FSetReal = unsafe extern "C" fn(Comp, *const c_uint, usize, *const f64) -> c_int;
type FSetInteger = unsafe extern "C" fn(Comp, *const c_uint, usize, *const c_int) -> c_int;

/// The fmi2* functions of one implementation (a dlopen'ed .so or the linked rlib).
#[derive(Clone, Copy)]
struct Api {
    instantiate: FInstantiate,
    free: FFree,
    setup: FSetup,
    enter: FMode,
    exit: FMode,
    terminate: FMode,
    do_step: FDoStep,
    get_real: FGetReal,
    set_real: FSetReal,
    set_integer: FSetInteger,
}

impl Api {
    fn dlopen(path: &str) -> Api {
        // SAFETY: the library is an FMI 2.0 FMU binary; it is leaked, so the symbols stay valid.
        let lib: &'static libloading::Library = Box::leak(Box::new(unsafe {
            libloading::Library::new(path).unwrap_or_else(|e| die(&format!("dlopen {path}: {e}")))
        }));
        macro_rules! sym {
            ($name:literal) => {
                // SAFETY: the FMI 2.0 signature of the symbol (fmi2Functions.h).
                *unsafe { lib.get($name) }
                    .unwrap_or_else(|e| die(&format!("missing {}: {e}", stringify!($name))))
            };
        }
        Api {
            instantiate: sym!(b"fmi2Instantiate"),
            free: sym!(b"fmi2FreeInstance"),
            setup: sym!(b"fmi2SetupExperiment"),
            enter: sym!(b"fmi2EnterInitializationMode"),
            exit: sym!(b"fmi2ExitInitializationMode"),
            terminate: sym!(b"fmi2Terminate"),
            do_step: sym!(b"fmi2DoStep"),
            get_real: sym!(b"fmi2GetReal"),
            set_real: sym!(b"fmi2SetReal"),
            set_integer: sym!(b"fmi2SetInteger"),
        }
    }

    /// The same exported functions, linked statically from the rlib.
    fn linked() -> Api {
        Api {
            instantiate: ffi::fmi2Instantiate,
            free: ffi::fmi2FreeInstance,
            setup: ffi::fmi2SetupExperiment,
            enter: ffi::fmi2EnterInitializationMode,
            exit: ffi::fmi2ExitInitializationMode,
            terminate: ffi::fmi2Terminate,
            do_step: ffi::fmi2DoStep,
            get_real: ffi::fmi2GetReal,
            set_real: ffi::fmi2SetReal,
            set_integer: ffi::fmi2SetInteger,
        }
    }
}

fn die(msg: &str) -> ! {
    eprintln!("servo-bench: {msg}");
    std::process::exit(2)
}

fn ok(s: c_int, what: &str) {
    if s > Status::Warning as c_int {
        die(&format!("{what} returned status {s}"));
    }
}

// ------------------------------------------------------------------ experiments

#[derive(Clone, Debug)]
enum InputPlan {
    Const,
    /// vr takes `value` from the first communication point t_k ≥ t − 1e-9.
    Step {
        vr: u32,
        t: f64,
        before: f64,
        value: f64,
    },
    /// vr = amp sin(2π f t_k), set before every step (zero-order hold).
    Sine {
        vr: u32,
        amp: f64,
        freq: f64,
    },
}

impl InputPlan {
    fn at(&self, t: f64) -> Option<(u32, f64)> {
        match *self {
            InputPlan::Const => None,
            InputPlan::Step {
                vr,
                t: ts,
                before,
                value,
            } => Some((vr, if t < ts - 1e-9 { before } else { value })),
            InputPlan::Sine { vr, amp, freq } => {
                Some((vr, amp * (2.0 * std::f64::consts::PI * freq * t).sin()))
            }
        }
    }
}

#[derive(Clone, Debug)]
struct Cfg {
    reals: Vec<(u32, f64)>,
    ints: Vec<(u32, i32)>,
    rtol: f64,
    h: f64,
    t_end: f64,
    input: InputPlan,
}

impl Cfg {
    fn steps(&self) -> usize {
        (self.t_end / self.h).round() as usize
    }
    /// All Real values at t = 0 by value reference: start values, overrides, first input.
    fn start_reals(&self) -> Vec<f64> {
        let mut r: Vec<f64> = M::variables().iter().map(|v| v.start).collect();
        for &(vr, v) in &self.reals {
            r[vr as usize] = v;
        }
        if let Some((vr, v)) = self.input.at(0.0) {
            r[vr as usize] = v;
        }
        r
    }
}

fn real_vr(name: &str) -> u32 {
    M::variables()
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| die(&format!("no Real variable {name}")))
        .vr
}

fn enum_vr(name: &str) -> u32 {
    M::enum_variables()
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| die(&format!("no Integer variable {name}")))
        .vr
}

/// The value reference of the output y (the bench reads only it).
static VR_Y: std::sync::LazyLock<u32> =
    std::sync::LazyLock::new(|| variables::real_vr("y").expect("the output y"));

/// An instance through `api`, set up, parameterised and initialized.
fn instantiate(api: &Api, cfg: &Cfg, name: &str) -> Comp {
    let cb = CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let name = CString::new(name).unwrap();
    // Another build's .so (a baseline kept by the bench) checks its own GUID: SERVO_BENCH_GUID.
    let token = std::env::var("SERVO_BENCH_GUID")
        .unwrap_or_else(|_| variables::INSTANTIATION_TOKEN.to_string());
    let guid = CString::new(token).unwrap();
    // SAFETY: FMI 2.0 calls with valid pointers; the callback struct is copied by the FMU.
    unsafe {
        let c = (api.instantiate)(name.as_ptr(), 1, guid.as_ptr(), std::ptr::null(), &cb, 0, 0);
        if c.is_null() {
            die("fmi2Instantiate returned NULL");
        }
        ok(
            (api.setup)(c, 1, cfg.rtol, 0.0, 0, 0.0),
            "fmi2SetupExperiment",
        );
        ok((api.enter)(c), "fmi2EnterInitializationMode");
        for &(vr, v) in &cfg.ints {
            ok((api.set_integer)(c, &vr, 1, &v), "fmi2SetInteger");
        }
        for &(vr, v) in &cfg.reals {
            ok((api.set_real)(c, &vr, 1, &v), "fmi2SetReal");
        }
        if let Some((vr, v)) = cfg.input.at(0.0) {
            ok((api.set_real)(c, &vr, 1, &v), "fmi2SetReal");
        }
        ok((api.exit)(c), "fmi2ExitInitializationMode");
        c
    }
}

/// One whole run through the C ABI (instantiate .. free): wall time [s]; y at every
/// communication point into `traj`; the duration of each fmi2DoStep [ns] into `per_step`.
fn run_api(api: &Api, cfg: &Cfg, traj: &mut Vec<f64>, mut per_step: Option<&mut Vec<u32>>) -> f64 {
    let n = cfg.steps();
    traj.clear();
    traj.reserve(n + 1);
    let t0 = Instant::now();
    let c = instantiate(api, cfg, "bench");
    let mut y = 0.0;
    // SAFETY: valid instance and one-element arrays.
    unsafe {
        ok((api.get_real)(c, &*VR_Y, 1, &mut y), "fmi2GetReal");
        traj.push(y);
        for k in 0..n {
            let t = k as f64 * cfg.h;
            if let Some((vr, v)) = cfg.input.at(t) {
                ok((api.set_real)(c, &vr, 1, &v), "fmi2SetReal");
            }
            match per_step.as_deref_mut() {
                Some(ps) => {
                    let s0 = Instant::now();
                    ok((api.do_step)(c, t, cfg.h, 1), "fmi2DoStep");
                    ps.push(s0.elapsed().as_nanos() as u32);
                }
                None => ok((api.do_step)(c, t, cfg.h, 1), "fmi2DoStep"),
            }
            ok((api.get_real)(c, &*VR_Y, 1, &mut y), "fmi2GetReal");
            traj.push(y);
        }
        ok((api.terminate)(c), "fmi2Terminate");
        (api.free)(c);
    }
    t0.elapsed().as_secs_f64()
}

/// An initialized `Instance` (the code behind the C ABI), for statistics and RK4.
fn rlib_instance(cfg: &Cfg) -> Instance<M> {
    let mut inst = Instance::<M>::new(
        Interface::CoSimulation,
        M::INSTANTIATION_TOKEN,
        None,
        None,
        false,
    )
    .unwrap_or_else(|e| die(&e.1));
    let st = |s: Status, w: &str| {
        if s > Status::Warning {
            die(&format!("{w}: {s:?}"))
        }
    };
    st(inst.setup_experiment(Some(cfg.rtol), 0.0, None), "setup");
    st(inst.enter_initialization_mode(), "enter");
    for &(vr, v) in &cfg.ints {
        st(inst.set_integer(&[vr], &[v]), "set_integer");
    }
    for &(vr, v) in &cfg.reals {
        st(inst.set_real(&[vr], &[v]), "set_real");
    }
    if let Some((vr, v)) = cfg.input.at(0.0) {
        st(inst.set_real(&[vr], &[v]), "set_real");
    }
    st(inst.exit_initialization_mode(), "exit");
    inst
}

/// One run through `Instance` (the rlib); returns wall time [s] and the solver statistics.
fn run_rlib(
    cfg: &Cfg,
    traj: &mut Vec<f64>,
    steps_trace: &mut Vec<f64>,
) -> (f64, servo_cylinder::solver::Stats) {
    let n = cfg.steps();
    traj.clear();
    steps_trace.clear();
    let t0 = Instant::now();
    let mut inst = rlib_instance(cfg);
    let mut y = [0.0];
    inst.get_real(&[*VR_Y], &mut y);
    traj.push(y[0]);
    for k in 0..n {
        let t = k as f64 * cfg.h;
        if let Some((vr, v)) = cfg.input.at(t) {
            inst.set_real(&[vr], &[v]);
        }
        if inst.do_step(t, cfg.h) != Status::Ok {
            die(&format!("do_step failed at t = {t}"));
        }
        inst.get_real(&[*VR_Y], &mut y);
        traj.push(y[0]);
        let st = inst.model().expect("model").stats();
        steps_trace.push(st.steps as f64);
        steps_trace.push(st.rejected as f64);
    }
    let wall = t0.elapsed().as_secs_f64();
    (wall, inst.model().expect("model").stats())
}

/// Fixed-step classical RK4 on the model's `Dynamics` (HybridSystem<12>), `sub` steps per
/// communication step, `settle()` after every step (mode switches at step ends, no location).
/// Returns wall time [s] and rhs evaluations.
fn run_rk4(cfg: &Cfg, sub: usize, traj: &mut Vec<f64>) -> (f64, u64) {
    let n = cfg.steps();
    traj.clear();
    traj.reserve(n + 1);
    let t_wall = Instant::now();
    let inst = rlib_instance(cfg);
    let model = inst.model().expect("model");
    let mut sys = model.sys.clone();
    let mut x = model.x;
    let mut reals = cfg.start_reals();
    let motion = sys.p.motion_input();
    let y_of = |x: &[f64; N_STATES]| x[servo_cylinder::model::Y];
    traj.push(y_of(&x));
    let dt = cfg.h / sub as f64;
    let mut evals = 0u64;
    let (mut k1, mut k2, mut k3, mut k4) = (
        [0.0; N_STATES],
        [0.0; N_STATES],
        [0.0; N_STATES],
        [0.0; N_STATES],
    );
    for k in 0..n {
        let t = k as f64 * cfg.h;
        if let Some((vr, v)) = cfg.input.at(t) {
            reals[vr as usize] = v;
        }
        let r = &reals;
        // The inputs the FMU's do_step would build, held over the step (zero-order hold);
        // fields set one by one so that new ones keep their initialized values.
        let mut track: InputTrack = sys.inputs;
        track.t0 = t;
        track.value = Inputs::gather(r);
        track.rate = Inputs::default();
        sys.inputs = track;
        let _ = sys.settle(t, &mut x);
        for j in 0..sub {
            let tj = t + j as f64 * dt;
            let mut xs = x;
            sys.rhs(tj, &x, &mut k1);
            for i in 0..N_STATES {
                xs[i] = x[i] + 0.5 * dt * k1[i];
            }
            sys.rhs(tj + 0.5 * dt, &xs, &mut k2);
            for i in 0..N_STATES {
                xs[i] = x[i] + 0.5 * dt * k2[i];
            }
            sys.rhs(tj + 0.5 * dt, &xs, &mut k3);
            for i in 0..N_STATES {
                xs[i] = x[i] + dt * k3[i];
            }
            sys.rhs(tj + dt, &xs, &mut k4);
            for i in 0..N_STATES {
                x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            evals += 4;
            let _ = sys.settle(tj + dt, &mut x);
        }
        if !x.iter().all(|v| v.is_finite()) {
            // Unstable at this step size: report it as an infinite error.
            traj.resize(n + 1, f64::NAN);
            return (t_wall.elapsed().as_secs_f64(), evals);
        }
        traj.push(if motion { f64::NAN } else { y_of(&x) });
    }
    (t_wall.elapsed().as_secs_f64(), evals)
}

#[repr(C)]
struct Timespec {
    tv_sec: i64,
    tv_nsec: i64,
}
extern "C" {
    fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
}

/// CPU time of the calling thread [s] (Linux CLOCK_THREAD_CPUTIME_ID).
fn thread_cpu_s() -> f64 {
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid out pointer; clock id 3 = CLOCK_THREAD_CPUTIME_ID on Linux.
    unsafe { clock_gettime(3, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn write_traj(path: &str, traj: &[f64]) {
    let mut bytes = Vec::with_capacity(traj.len() * 8);
    for v in traj {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(path, bytes).unwrap_or_else(|e| die(&format!("{path}: {e}")));
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn json_list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:.9e}")).collect();
    format!("[{}]", items.join(","))
}

// ------------------------------------------------------------------ command line

struct Args {
    cmd: String,
    lib: Option<String>,
    cfg: Cfg,
    reps: usize,
    traj: Option<String>,
    per_step: bool,
    subs: Vec<usize>,
    threads: usize,
    n: usize,
    warm: usize,
    backtrace: bool,
    out: Option<String>,
}

fn parse_args() -> Args {
    let mut it = std::env::args().skip(1);
    let cmd = it
        .next()
        .unwrap_or_else(|| die("usage: servo-bench CMD [options] (see bench/README.md)"));
    let mut a = Args {
        cmd,
        lib: None,
        cfg: Cfg {
            reals: vec![],
            ints: vec![],
            rtol: variables::DEFAULT_EXPERIMENT.tolerance,
            h: variables::DEFAULT_EXPERIMENT.step_size,
            t_end: variables::DEFAULT_EXPERIMENT.stop_time,
            input: InputPlan::Const,
        },
        reps: 1,
        traj: None,
        per_step: false,
        subs: vec![],
        threads: 2,
        n: 1_000_000,
        warm: 0,
        backtrace: false,
        out: None,
    };
    let num = |s: Option<String>, what: &str| -> f64 {
        s.as_deref()
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| die(&format!("{what} needs a number")))
    };
    while let Some(opt) = it.next() {
        match opt.as_str() {
            "--lib" => a.lib = it.next(),
            "--out" => a.out = it.next(),
            "--set" => {
                let kv = it.next().unwrap_or_else(|| die("--set NAME=VALUE"));
                let (k, v) = kv
                    .split_once('=')
                    .unwrap_or_else(|| die("--set NAME=VALUE"));
                a.cfg.reals.push((real_vr(k), num(Some(v.into()), k)));
            }
            "--int" => {
                let kv = it.next().unwrap_or_else(|| die("--int NAME=VALUE"));
                let (k, v) = kv
                    .split_once('=')
                    .unwrap_or_else(|| die("--int NAME=VALUE"));
                a.cfg.ints.push((enum_vr(k), num(Some(v.into()), k) as i32));
            }
            "--rtol" => a.cfg.rtol = num(it.next(), "--rtol"),
            "--h" => a.cfg.h = num(it.next(), "--h"),
            "--tend" => a.cfg.t_end = num(it.next(), "--tend"),
            "--reps" => a.reps = num(it.next(), "--reps") as usize,
            "--threads" => a.threads = num(it.next(), "--threads") as usize,
            "--n" => a.n = num(it.next(), "--n") as usize,
            "--warm" => a.warm = num(it.next(), "--warm") as usize,
            "--traj" => a.traj = it.next(),
            "--per-step" => a.per_step = true,
            "--backtrace" => a.backtrace = true,
            "--sub" => {
                a.subs = it
                    .next()
                    .unwrap_or_default()
                    .split(',')
                    .map(|s| s.parse().unwrap_or_else(|_| die("--sub N,N,...")))
                    .collect()
            }
            "--input" => {
                let s = it.next().unwrap_or_else(|| die("--input PLAN"));
                let p: Vec<&str> = s.split(':').collect();
                let f = |i: usize| -> f64 {
                    p.get(i)
                        .and_then(|v| v.parse().ok())
                        .unwrap_or_else(|| die("bad --input"))
                };
                a.cfg.input = match p[0] {
                    "const" => InputPlan::Const,
                    "step" => InputPlan::Step {
                        vr: real_vr(p[1]),
                        t: f(2),
                        before: f(3),
                        value: f(4),
                    },
                    "sine" => InputPlan::Sine {
                        vr: real_vr(p[1]),
                        amp: f(2),
                        freq: f(3),
                    },
                    _ => die("--input const | step:NAME:T:BEFORE:AFTER | sine:NAME:AMP:FREQ"),
                };
            }
            _ => die(&format!("unknown option {opt}")),
        }
    }
    a
}

fn lib_api(a: &Args) -> Api {
    Api::dlopen(a.lib.as_deref().unwrap_or_else(|| die("--lib PATH needed")))
}

fn main() {
    let a = parse_args();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match a.cmd.as_str() {
        // modelDescription.xml of the linked crate (for packaging when the bin cannot build).
        "md" => {
            let path = a.out.as_deref().unwrap_or_else(|| die("md --out FILE"));
            let md = variables::model_description(None).unwrap_or_else(|e| die(&e));
            let xml = servo_cylinder::fmi2::description::to_xml(&md).unwrap_or_else(|e| die(&e));
            std::fs::write(path, xml).unwrap();
            writeln!(out, "{{\"guid\":\"{}\"}}", variables::INSTANTIATION_TOKEN.as_str()).unwrap();
        }
        // Timed whole runs through the C ABI of a dlopen'ed .so.
        "cabi" => {
            let api = lib_api(&a);
            let mut traj = Vec::new();
            let mut walls = Vec::new();
            let mut per = Vec::new();
            let mut cpus = Vec::new();
            for r in 0..a.reps.max(1) {
                per.clear();
                let want = a.per_step && r == a.reps.max(1) - 1;
                let c0 = thread_cpu_s();
                walls.push(run_api(&api, &a.cfg, &mut traj, want.then_some(&mut per)));
                cpus.push(thread_cpu_s() - c0);
            }
            if let Some(p) = &a.traj {
                write_traj(p, &traj);
            }
            let mut w = walls.clone();
            let med = median(&mut w);
            let mut extra = String::new();
            if !per.is_empty() {
                let mut ps: Vec<f64> = per.iter().map(|&v| v as f64).collect();
                ps.sort_by(f64::total_cmp);
                let q = |f: f64| ps[((ps.len() - 1) as f64 * f).round() as usize];
                extra = format!(
                    ",\"step_ns_median\":{:.1},\"step_ns_p99\":{:.1},\"step_ns_p999\":{:.1},\"step_ns_max\":{:.1}",
                    q(0.5), q(0.99), q(0.999), ps[ps.len() - 1]
                );
            }
            writeln!(
                out,
                "{{\"via\":\"cabi\",\"rtol\":{:e},\"comm_steps\":{},\"wall_s\":{},\"median_s\":{:.9e},\"cpu_median_s\":{:.9e},\"y_end\":{:.17e}{extra}}}",
                a.cfg.rtol,
                a.cfg.steps(),
                json_list(&walls),
                med,
                median(&mut cpus),
                traj.last().copied().unwrap_or(f64::NAN)
            )
            .unwrap();
        }
        // Runs through Instance (rlib): solver statistics (and a trajectory).
        "rlib" => {
            let mut traj = Vec::new();
            let mut walls = Vec::new();
            let mut stats = Default::default();
            let mut trace = Vec::new();
            for _ in 0..a.reps.max(1) {
                let (w, s) = run_rlib(&a.cfg, &mut traj, &mut trace);
                walls.push(w);
                stats = s;
            }
            if let Some(p) = &a.traj {
                write_traj(p, &traj);
            }
            if let Some(p) = &a.out {
                // cumulative (accepted, rejected) internal steps after each communication step
                write_traj(p, &trace);
            }
            let s: servo_cylinder::solver::Stats = stats;
            writeln!(
                out,
                "{{\"via\":\"rlib\",\"rtol\":{:e},\"comm_steps\":{},\"wall_s\":{},\"median_s\":{:.9e},\"steps\":{},\"rejected\":{},\"rhs_evals\":{},\"jacobians\":{},\"events\":{},\"kinks\":{},\"explicit_steps\":{},\"y_end\":{:.17e}}}",
                a.cfg.rtol, a.cfg.steps(), json_list(&walls), median(&mut walls), s.steps, s.rejected, s.rhs_evals, s.jacobians, s.events, s.kinks, s.explicit_steps,
                traj.last().copied().unwrap_or(f64::NAN)
            )
            .unwrap();
        }
        // Fixed-step RK4 on Dynamics; one line per number of substeps per communication step.
        "rk4" => {
            let subs = if a.subs.is_empty() {
                vec![1]
            } else {
                a.subs.clone()
            };
            for &sub in &subs {
                let mut traj = Vec::new();
                let mut walls = Vec::new();
                let mut evals = 0;
                let mut cpus = Vec::new();
                for _ in 0..a.reps.max(1) {
                    let c0 = thread_cpu_s();
                    let (w, e) = run_rk4(&a.cfg, sub, &mut traj);
                    cpus.push(thread_cpu_s() - c0);
                    walls.push(w);
                    evals = e;
                }
                if let Some(p) = &a.traj {
                    write_traj(&p.replace("{sub}", &sub.to_string()), &traj);
                }
                writeln!(
                    out,
                    "{{\"via\":\"rk4\",\"sub\":{sub},\"h_s\":{:e},\"steps\":{},\"rhs_evals\":{evals},\"wall_s\":{},\"median_s\":{:.9e},\"cpu_median_s\":{:.9e}}}",
                    a.cfg.h / sub as f64,
                    a.cfg.steps() * sub,
                    json_list(&walls),
                    median(&mut walls),
                    median(&mut cpus)
                )
                .unwrap();
            }
        }
        // Instances 1 -> N on N threads, each its own instance through the C ABI.
        "threads" => {
            let api = lib_api(&a);
            let (mut single, mut single_cpu) = (Vec::new(), Vec::new());
            let mut multi = Vec::new();
            let (mut each, mut each_cpu) = (Vec::new(), Vec::new());
            for _ in 0..a.reps.max(1) {
                let mut traj = Vec::new();
                let c0 = thread_cpu_s();
                single.push(run_api(&api, &a.cfg, &mut traj, None));
                single_cpu.push(thread_cpu_s() - c0);
                let barrier = Barrier::new(a.threads);
                let t0 = Instant::now();
                let walls: Vec<(f64, f64)> = std::thread::scope(|s| {
                    let hs: Vec<_> = (0..a.threads)
                        .map(|_| {
                            s.spawn(|| {
                                let mut traj = Vec::new();
                                barrier.wait();
                                let c0 = thread_cpu_s();
                                let w = run_api(&api, &a.cfg, &mut traj, None);
                                (w, thread_cpu_s() - c0)
                            })
                        })
                        .collect();
                    hs.into_iter().map(|h| h.join().unwrap()).collect()
                });
                multi.push(t0.elapsed().as_secs_f64());
                each.extend(walls.iter().map(|w| w.0));
                each_cpu.extend(walls.iter().map(|w| w.1));
            }
            writeln!(
                out,
                "{{\"threads\":{},\"single_s\":{},\"multi_s\":{},\"each_s\":{},\"single_median_s\":{:.9e},\"multi_median_s\":{:.9e},\"each_median_s\":{:.9e},\"single_cpu_median_s\":{:.9e},\"each_cpu_median_s\":{:.9e}}}",
                a.threads, json_list(&single), json_list(&multi), json_list(&each),
                median(&mut single.clone()), median(&mut multi.clone()), median(&mut each.clone()),
                median(&mut single_cpu), median(&mut each_cpu)
            )
            .unwrap();
        }
        // Bare fmi2DoStep of a system at rest, and Set+Get pairs, through the C ABI.
        "rest" => {
            let api = lib_api(&a);
            let c = instantiate(&api, &a.cfg, "rest");
            let h = a.cfg.h;
            let mut t = 0.0;
            let mut k = 0u64;
            for _ in 0..a.warm {
                // SAFETY: c is the live instance made above.
                ok(unsafe { (api.do_step)(c, t, h, 1) }, "fmi2DoStep");
                k += 1;
                t = k as f64 * h;
            }
            let mut walls = Vec::new();
            for _ in 0..a.reps.max(1) {
                let t0 = Instant::now();
                for _ in 0..a.n {
                    // SAFETY: c is the live instance made above.
                    ok(unsafe { (api.do_step)(c, t, h, 1) }, "fmi2DoStep");
                    k += 1;
                    t = k as f64 * h;
                }
                walls.push(t0.elapsed().as_secs_f64() * 1e9 / a.n as f64);
            }
            let (vu, mut y) = (real_vr("u"), 0.0);
            let mut pair = Vec::new();
            // SAFETY: valid instance, one-element arrays.
            unsafe {
                // SetReal of u to the value it holds: the state of the run is unchanged.
                let mut u_now = 0.0;
                ok((api.get_real)(c, &vu, 1, &mut u_now), "fmi2GetReal");
                for _ in 0..a.reps.max(1) {
                    let t0 = Instant::now();
                    for _ in 0..a.n {
                        ok((api.set_real)(c, &vu, 1, &u_now), "fmi2SetReal");
                        ok((api.get_real)(c, &*VR_Y, 1, &mut y), "fmi2GetReal");
                    }
                    pair.push(t0.elapsed().as_secs_f64() * 1e9 / a.n as f64);
                }
                ok((api.terminate)(c), "fmi2Terminate");
                (api.free)(c);
            }
            // Internal steps per DoStep at rest, from the rlib.
            let mut inst = rlib_instance(&a.cfg);
            let mut t = 0.0;
            let mut k = 0u64;
            for _ in 0..a.warm {
                inst.do_step(t, h);
                k += 1;
                t = k as f64 * h;
            }
            let s0 = inst.model().unwrap().stats();
            let m = 10_000;
            for _ in 0..m {
                inst.do_step(t, h);
                k += 1;
                t = k as f64 * h;
            }
            let s1 = inst.model().unwrap().stats();
            writeln!(
                out,
                "{{\"ns_per_dostep\":{},\"ns_per_dostep_median\":{:.3},\"ns_per_set_get_pair\":{},\"ns_per_pair_median\":{:.3},\"internal_steps_per_dostep\":{:.4},\"rhs_per_dostep\":{:.4},\"y\":{:.17e}}}",
                json_list(&walls), median(&mut walls.clone()), json_list(&pair), median(&mut pair.clone()),
                (s1.steps - s0.steps) as f64 / m as f64, (s1.rhs_evals - s0.rhs_evals) as f64 / m as f64, y
            )
            .unwrap();
        }
        // Allocations during SetReal / DoStep / GetReal after `warm` communication steps,
        // through the rlib's exported fmi2* functions.
        "alloc" => {
            let api = Api::linked();
            let c = instantiate(&api, &a.cfg, "alloc");
            let h = a.cfg.h;
            let n = a.cfg.steps();
            let outs: Vec<u32> = ["y", "v", "p_A", "p_B", "x_v", "F_f", "u_valve", "p_supply"]
                .iter()
                .map(|s| real_vr(s))
                .collect();
            let mut vals = vec![0.0; outs.len()];
            BACKTRACE_ON.store(a.backtrace, Relaxed);
            let vr_f = real_vr("F_ext");
            let fallback = (vr_f, a.cfg.start_reals()[vr_f as usize]);
            // SAFETY: valid instance and arrays.
            unsafe {
                for k in 0..n {
                    let t = k as f64 * h;
                    if k == a.warm {
                        COUNT_ON.store(true, Relaxed);
                    }
                    let (vr, v) = a.cfg.input.at(t).unwrap_or(fallback);
                    CALL.store(3, Relaxed);
                    ok((api.set_real)(c, &vr, 1, &v), "fmi2SetReal");
                    CALL.store(1, Relaxed);
                    ok((api.do_step)(c, t, h, 1), "fmi2DoStep");
                    CALL.store(2, Relaxed);
                    ok(
                        (api.get_real)(c, outs.as_ptr(), outs.len(), vals.as_mut_ptr()),
                        "fmi2GetReal",
                    );
                    CALL.store(0, Relaxed);
                }
                COUNT_ON.store(false, Relaxed);
                ok((api.terminate)(c), "fmi2Terminate");
                (api.free)(c);
            }
            let g = |i: usize| ALLOCS[i].load(Relaxed);
            let b = |i: usize| BYTES[i].load(Relaxed);
            let counted = n.saturating_sub(a.warm);
            let traces = TRACES.lock().unwrap();
            let tr: Vec<String> = traces
                .iter()
                .map(|(t, k)| format!("{{\"count\":{k},\"trace\":{}}}", json_str(t)))
                .collect();
            writeln!(
                out,
                "{{\"calls_each\":{counted},\"dostep_allocs\":{},\"dostep_bytes\":{},\"getreal_allocs\":{},\"getreal_bytes\":{},\"setreal_allocs\":{},\"setreal_bytes\":{},\"other_allocs\":{},\"traces\":[{}]}}",
                g(1), b(1), g(2), b(2), g(3), b(3), g(0), tr.join(",")
            )
            .unwrap();
        }
        _ => die("commands: md cabi rlib rk4 threads rest alloc"),
    }
}

fn json_str(s: &str) -> String {
    let mut o = String::from("\"");
    for ch in s.chars() {
        match ch {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '\n' => o.push_str("\\n"),
            c if (c as u32) < 0x20 => o.push_str(&format!("\\u{:04x}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}
