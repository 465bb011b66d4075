//! Fuzzes the FMU's C ABI: random sequences of FMI 2.0 calls with random arguments, made
//! through the exported `extern "C"` functions exactly as a master would make them, over up to
//! three instances at once.
//!
//! The input bytes are a program: up to `MAX_OPS` operations, each an opcode byte followed by
//! its arguments (decoded with `arbitrary::Unstructured`, so a short input simply ends the
//! program). Values are drawn mostly from plausible ranges (value references 0..41, numbers
//! inside a variable's limits, step sizes 1e-6..1e-2, the communication point the FMU is at) and
//! sometimes from hostile ones (huge value references, NaN, ±inf, subnormals, wrong times,
//! NULL arrays with nvr > 0, wrong GUIDs, NULL callbacks, mutated serialized states).
//!
//! The harness tracks which components and FMU states are alive and never passes a dangling
//! pointer (that would be undefined behaviour of the harness, not a bug of the FMU); a NULL
//! component or a harness-owned "foreign" buffer that is not an FMU object stands for a wrong
//! pointer. Everything is freed at the end of each input.
//!
//! Invariants checked after every call (a violation panics, which libFuzzer reports as a crash):
//! - every returned status is one of fmi2OK..fmi2Fatal (0..=4), never fmi2Pending;
//! - fmi2GetReal returning fmi2OK wrote every requested value, and each is finite; so did the
//!   model-exchange getters (states, derivatives, event indicators, nominals > 0, directional
//!   derivatives), and fmi2NewDiscreteStates asks for no further iteration and no time event;
//! - fmi2Instantiate returns an instance exactly when its arguments are valid;
//! - an FMU state made by this FMU can always be restored (fmi2SetFMUstate returns fmi2OK),
//!   and its serialization deserializes again (fmi2DeSerializeFMUstate returns fmi2OK);
//! - fmi2GetFMUstate / fmi2FreeFMUstate set or clear the state pointer as the standard says;
//! - status queries that return fmi2OK give sane values (finite time, 0/1 boolean);
//! - the logger gets "%s", a non-NULL category and message, the environment it was given and a
//!   status in 0..=4;
//! - no panic happens inside the FMU: the FMU catches panics and turns them into fmi2Error,
//!   but a caught panic is still an internal bug, so the harness reports it (set
//!   FMI_FUZZ_TOLERATE_CAUGHT_PANICS=1 to let such inputs pass and keep fuzzing past one).
//!
//! libFuzzer's leak check (AddressSanitizer) catches memory that an input leaves behind.

#![no_main]
// Whether an exported function is a safe or an unsafe fn changes as the FMU grows; every call
// is made inside `unsafe` so the harness builds either way.
#![allow(unused_unsafe)]

use std::cell::{Cell, RefCell};
use std::ffi::{c_char, c_int, c_void, CStr};
use std::ptr::{null, null_mut};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Once;

use libfuzzer_sys::arbitrary::Unstructured;
use libfuzzer_sys::fuzz_target;
use servo_cylinder::fmi2::ffi::{self, CallbackFunctions, Component, FmuState};
use servo_cylinder::fmi2::instance::Instance;
use servo_cylinder::fmi2::state_blob::fnv1a;
use servo_cylinder::fmi2::{Causality, EnumVariable, Model, StateVariable, Variable};
use servo_cylinder::model::variables;
use servo_cylinder::ExportedModel;

static INSTANTIATION_TOKEN: &std::sync::LazyLock<servo_cylinder::fmi2::Guid> =
    <ExportedModel as Model>::INSTANTIATION_TOKEN;
/// Real variables, by value reference.
static VARIABLES: &servo_cylinder::fmi2::Table<Variable, { variables::N_REALS }> =
    &variables::VARIABLES;
/// Enumeration parameters (FMI Integer), by value reference.
static ENUMS: &servo_cylinder::fmi2::Table<EnumVariable, { variables::N_ENUMS }> =
    &variables::ENUM_VARIABLES;
/// Continuous states (model exchange), in state-vector order.
const STATES: &[StateVariable] = <ExportedModel as Model>::STATES;
const N_INDICATORS: usize = <ExportedModel as Model>::EVENT_INDICATORS.len();

const MAX_OPS: usize = 64;
const N_COMPONENTS: usize = 3;
const N_STATES: usize = 4;
const N_BLOBS: usize = 4;
const MAX_NVR: usize = 8;

/// FMI_FUZZ_TRACE=1 prints every call with its arguments and result (to read a reproducer).
static TRACE: AtomicBool = AtomicBool::new(false);

macro_rules! trace {
    ($($a:tt)*) => {
        if TRACE.load(Ordering::Relaxed) {
            eprintln!($($a)*);
        }
    };
}

// ---------------------------------------------------------------------------------------------
// Callbacks: a logger that only checks its arguments and counts.

/// The logger as the FMU calls it. The FMU always passes the format "%s" and one string, so a
/// non-variadic callee with that sixth argument receives it (x86_64 SysV passes the first six
/// integer arguments in registers either way); the same trick as tests/c_abi.rs.
type LoggerFn =
    extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, *const c_char);

/// fmi2CallbackFunctions with the non-variadic logger; layout-identical to the FMU's.
#[repr(C)]
struct Callbacks {
    logger: Option<LoggerFn>,
    allocate: Option<extern "C" fn(usize, usize) -> *mut c_void>,
    free: Option<extern "C" fn(*mut c_void)>,
    step_finished: Option<extern "C" fn(*mut c_void, c_int)>,
    env: *mut c_void,
}
const _: () = assert!(
    std::mem::size_of::<Callbacks>() == std::mem::size_of::<CallbackFunctions>()
        && std::mem::align_of::<Callbacks>() == std::mem::align_of::<CallbackFunctions>()
);

/// The componentEnvironment the harness hands out; the logger checks it gets it back.
static ENV_TAG: u64 = 0x454e_565f_5441_4721;
static LOG_LINES: AtomicU64 = AtomicU64::new(0);

fn env_ptr() -> *mut c_void {
    &ENV_TAG as *const u64 as *mut c_void
}

extern "C" fn logger(
    env: *mut c_void,
    name: *const c_char,
    status: c_int,
    category: *const c_char,
    fmt: *const c_char,
    msg: *const c_char,
) {
    // A panic here cannot unwind out of an extern "C" fn: it aborts, and libFuzzer reports it.
    assert!(
        env.is_null() || env == env_ptr(),
        "logger got a foreign componentEnvironment"
    );
    assert!(
        !name.is_null() && !category.is_null() && !fmt.is_null() && !msg.is_null(),
        "logger got a NULL string"
    );
    assert!((0..=4).contains(&status), "logger got status {status}");
    // SAFETY: the FMU passes NUL-terminated strings (AddressSanitizer checks the reads).
    unsafe {
        assert_eq!(CStr::from_ptr(fmt).to_bytes(), b"%s", "logger format");
        let _ = CStr::from_ptr(name).to_bytes().len();
        let _ = CStr::from_ptr(category).to_bytes().len();
        let _ = CStr::from_ptr(msg).to_bytes().len();
    }
    LOG_LINES.fetch_add(1, Ordering::Relaxed);
    // SAFETY: as above.
    trace!("      log [{status}] {}: {}", unsafe { CStr::from_ptr(category) }.to_string_lossy(), unsafe {
        CStr::from_ptr(msg)
    }
    .to_string_lossy());
}

extern "C" fn allocate(_n: usize, _size: usize) -> *mut c_void {
    null_mut() // never called by this FMU; NULL means "out of memory", which is legal
}
extern "C" fn free_memory(_p: *mut c_void) {}
extern "C" fn step_finished(_env: *mut c_void, _status: c_int) {}

// ---------------------------------------------------------------------------------------------
// Panics inside FMU calls.

thread_local! {
    static IN_CALL: Cell<bool> = const { Cell::new(false) };
    static CAUGHT: RefCell<Option<String>> = const { RefCell::new(None) };
}
static HOOK: Once = Once::new();
static TOLERATE_CAUGHT: AtomicBool = AtomicBool::new(false);


/// Wraps libFuzzer's abort-on-panic hook: a panic while an FMI call runs is recorded (and left
/// to the FMU's catch_unwind); any other panic (an invariant of this harness) aborts as usual.
fn install_hook() {
    HOOK.call_once(|| {
        TOLERATE_CAUGHT.store(
            std::env::var_os("FMI_FUZZ_TOLERATE_CAUGHT_PANICS").is_some(),
            Ordering::Relaxed,
        );
        TRACE.store(std::env::var_os("FMI_FUZZ_TRACE").is_some(), Ordering::Relaxed);
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if IN_CALL.with(|c| c.get()) {
                eprintln!("panic inside an FMI call: {info}");
                CAUGHT.with(|c| *c.borrow_mut() = Some(info.to_string()));
                return;
            }
            prev(info);
        }));
    });
}

fn tolerate_caught() -> bool {
    TOLERATE_CAUGHT.load(Ordering::Relaxed)
}

/// Runs one FMI call with the panic recorder armed, then reports a recorded panic.
macro_rules! fmi {
    ($name:literal, $e:expr) => {{
        IN_CALL.with(|c| c.set(true));
        // SAFETY: every component the harness passes is live, NULL or a foreign (non-FMU)
        // pointer, never a freed one; pointer arguments point at buffers of their lengths.
        #[allow(unused_unsafe)]
        let r = unsafe { $e };
        IN_CALL.with(|c| c.set(false));
        trace!("    {} -> {:?}", $name, r);
        if let Some(msg) = CAUGHT.with(|c| c.borrow_mut().take()) {
            if !tolerate_caught() {
                panic!(
                    "{}: a panic inside the FMU (caught by it and turned into fmi2Error): {msg}",
                    $name
                );
            }
        }
        r
    }};
}

/// Checks a returned fmi2Status.
fn st(function: &str, s: c_int) -> c_int {
    assert!(
        (0..=4).contains(&s),
        "{function} returned {s}, not an fmi2Status in 0..=4 (fmi2Pending = 5 is never allowed here)"
    );
    s
}

const OK: c_int = 0;
const DISCARD: c_int = 2;

// ---------------------------------------------------------------------------------------------
// Decoding the input.

struct Gen<'a> {
    u: Unstructured<'a>,
}

/// Values that break naive code.
const SPECIAL: [f64; 24] = [
    0.0,
    -0.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    5e-324,
    -5e-324,
    1e-300,
    -1e-300,
    1e300,
    -1e300,
    f64::EPSILON,
    1.0,
    -1.0,
    0.5,
    1e9,
    1e12,
    -1e9,
    1e-15,
    2.0,
    1e-6,
];

/// Ordinary magnitudes, both signs.
const MODERATE: [f64; 16] = [
    1e-3, -1e-3, 0.1, -0.1, 1.0, -1.0, 10.0, -10.0, 1e3, -1e3, 1e5, -1e5, 1e6, -1e6, 3.7, -42.5,
];

/// Communication step sizes: small, so that an input runs fast.
const H_SMALL: [f64; 8] = [1e-6, 1e-5, 1e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2];

impl<'a> Gen<'a> {
    fn done(&self) -> bool {
        self.u.is_empty()
    }
    fn u8(&mut self) -> u8 {
        self.u.arbitrary().unwrap_or(0)
    }
    fn u16(&mut self) -> u16 {
        self.u.arbitrary().unwrap_or(0)
    }
    fn u32(&mut self) -> u32 {
        self.u.arbitrary().unwrap_or(0)
    }
    fn u64(&mut self) -> u64 {
        self.u.arbitrary().unwrap_or(0)
    }
    fn bool(&mut self) -> bool {
        self.u8() & 1 == 1
    }
    /// 0..n (n ≤ 256), from one byte.
    fn below(&mut self, n: usize) -> usize {
        self.u8() as usize % n
    }
    /// True with probability about 1/n.
    fn one_in(&mut self, n: usize) -> bool {
        self.below(n) == 0
    }
    fn ratio(&mut self) -> f64 {
        self.u16() as f64 / 65535.0
    }
    fn bytes(&mut self, max: usize) -> Vec<u8> {
        let n = (self.u16() as usize) % (max + 1);
        let n = n.min(self.u.len());
        self.u.bytes(n).map(|b| b.to_vec()).unwrap_or_default()
    }
    /// A C string from the input: arbitrary bytes (possibly not UTF-8) without interior NUL.
    fn c_string(&mut self, max: usize) -> Vec<u8> {
        let mut v: Vec<u8> = self.bytes(max).into_iter().filter(|&b| b != 0).collect();
        v.push(0);
        v
    }
    fn any_f64(&mut self) -> f64 {
        match self.below(8) {
            0..=3 => SPECIAL[self.below(SPECIAL.len())],
            4 | 5 => MODERATE[self.below(MODERATE.len())],
            6 => MODERATE[self.below(MODERATE.len())] * (1.0 + self.ratio()),
            _ => f64::from_bits(self.u64()),
        }
    }
    /// A value reference: mostly one of the model's, sometimes anything.
    fn vr(&mut self) -> u32 {
        match self.below(32) {
            0 => self.u32(),
            1 => [42, 43, 255, 256, u32::MAX, u32::MAX - 1, 1 << 31, 65536][self.below(8)],
            _ => self.below(VARIABLES.len()) as u32,
        }
    }
    /// A value for variable `vr`: mostly inside its limits, sometimes on or past them, sometimes
    /// anything at all.
    fn real_for(&mut self, vr: u32) -> f64 {
        let Some(v) = VARIABLES.get(vr as usize) else {
            return self.any_f64();
        };
        let lo = if v.min.is_finite() { v.min } else { -1e9 };
        let hi = if v.max.is_finite() { v.max } else { 1e9 };
        match self.below(16) {
            0..=2 => lo + self.ratio() * (hi - lo),
            3 | 4 => {
                // Log-uniform magnitude in [1e-12, max(|lo|, |hi|)], sign allowed if lo < 0.
                let top = lo.abs().max(hi.abs()).max(1e-12).log10();
                let e = -12.0 + self.ratio() * (top + 12.0);
                let m = 10f64.powf(e);
                let x = if lo < 0.0 && self.bool() { -m } else { m };
                x.clamp(lo, hi)
            }
            5..=8 => {
                let k = (self.u8() as i8) as f64 / 127.0;
                if v.start != 0.0 {
                    v.start * (1.0 + 0.5 * k)
                } else {
                    k * 1e-3
                }
            }
            9 | 10 => v.start,
            11 => {
                let b = [
                    lo,
                    hi,
                    lo.next_up(),
                    hi.next_down(),
                    lo.next_down(),
                    hi.next_up(),
                    lo - 1.0,
                    hi * 2.0,
                ];
                b[self.below(b.len())]
            }
            12 | 13 => self.any_f64(),
            _ => f64::from_bits(self.u64()),
        }
    }
    /// An Integer value reference: mostly an enumeration's, sometimes anything.
    fn int_vr(&mut self) -> u32 {
        match self.below(16) {
            0 => self.u32(),
            1 => [ENUMS.len() as u32, u32::MAX, 42, 1 << 31][self.below(4)],
            _ if ENUMS.is_empty() => self.below(4) as u32,
            _ => self.below(ENUMS.len()) as u32,
        }
    }
    /// A value for enumeration `vr`: mostly an item, sometimes just outside, sometimes anything.
    fn int_for(&mut self, vr: u32) -> c_int {
        let n = ENUMS.get(vr as usize).map_or(3, |e| e.items.len()) as c_int;
        match self.below(16) {
            0..=10 => 1 + self.below(n.max(1) as usize) as c_int,
            11 => [0, n + 1, -1, n][self.below(4)],
            12 => [c_int::MIN, c_int::MAX, c_int::MIN + 1, 256][self.below(4)],
            _ => self.u32() as c_int,
        }
    }
    fn tolerance(&mut self) -> f64 {
        match self.below(8) {
            0..=4 => [1e-6, 1e-4, 1e-3, 1e-5, 1e-8, 1e-2, 0.5, 1e-7][self.below(8)],
            _ => self.any_f64(),
        }
    }
    fn start_time(&mut self) -> f64 {
        match self.below(8) {
            0..=3 => 0.0,
            4 => [1.0, 10.0, 1e3, -1.0, 1e6, 0.25, -1e3, 1e-9][self.below(8)],
            _ => self.any_f64(),
        }
    }
    fn stop_time(&mut self, start: f64) -> f64 {
        match self.below(8) {
            0..=3 => start + [1.0, 10.0, 0.01, 0.1, 1e-3, 2.0, 100.0, 0.005][self.below(8)],
            4 => start,
            _ => self.any_f64(),
        }
    }
    /// A communication step size: small mostly, up to 0.1 sometimes, invalid rarely. A huge
    /// step is only taken where the time is huge too (to probe t + h overflowing): elsewhere
    /// it would integrate for seconds, which is a known cost bound, not something to re-find
    /// on every input.
    fn step_size(&mut self, t: f64) -> f64 {
        match self.below(32) {
            0..=25 => H_SMALL[self.below(H_SMALL.len())],
            26 | 27 => [0.02, 0.05, 0.1, 0.0333][self.below(4)],
            28 => 0.1 * self.ratio(),
            29 => [0.0, -1e-3, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 5e-324, 1e-300]
                [self.below(8)],
            30 if t.abs() >= 1e200 => [f64::MAX, 1e308, t.abs(), 1e300][self.below(4)],
            _ => f64::from_bits(self.u64()).abs().min(0.1),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The harness's view of the FMU objects.

#[derive(Clone, Copy)]
struct Slot {
    c: Component,
    /// Where the harness believes the instance is (the next communication point).
    t: f64,
}

const EMPTY: Slot = Slot { c: null_mut(), t: 0.0 };

/// Memory that is not an FMU object: stands for a wrong pointer. Large enough that the FMU's
/// (magic-checked) dereference stays inside it; filled with a pattern that is no magic.
#[repr(C, align(16))]
struct Foreign([u8; FOREIGN_BYTES]);
/// The instance holds the model inline: the 31 states' Jacobian, its packed copy, the Newton
/// matrix's factors and inverse (4 × 7.7 kB) and the valve members.
const FOREIGN_BYTES: usize = 65536;
const _: () = assert!(std::mem::size_of::<Instance<ExportedModel>>() + 64 <= FOREIGN_BYTES);

struct World {
    comps: [Slot; N_COMPONENTS],
    states: [FmuState; N_STATES],
    /// States replaced by fmi2DeSerializeFMUstate writing over a live one: the master's to free.
    orphans: Vec<FmuState>,
    blobs: [Option<Vec<u8>>; N_BLOBS],
    foreign: Box<Foreign>,
    /// Simulated time [s] this input has spent stepping the switching PWM member.
    pwm_time: f64,
}

impl World {
    fn new() -> World {
        World {
            comps: [EMPTY; N_COMPONENTS],
            states: [null_mut(); N_STATES],
            orphans: Vec::new(),
            blobs: Default::default(),
            foreign: Box::new(Foreign([0xa5; FOREIGN_BYTES])),
            pwm_time: 0.0,
        }
    }
    fn foreign_ptr(&mut self) -> *mut c_void {
        self.foreign.0.as_mut_ptr() as *mut c_void
    }
}

/// Simulated time [s] an input may spend on the pilot-operated valve's switching PWM drive:
/// not a bug but a cost — every period is two located events, and under AddressSanitizer a
/// simulated millisecond takes 7-15 ms, so a few 0.1 s steps would exceed the 10 s
/// timeout.
const PWM_TIME_BUDGET: f64 = 0.1;

/// Whether the instance `c` runs the switching PWM drive (asked through fmi2GetInteger).
fn switching_pwm(c: Component) -> bool {
    let item = |name: &str| -> Option<c_int> {
        let vr = ENUMS.iter().find(|e| e.name == name)?.vr;
        let mut v: c_int = 0;
        // SAFETY: one-element arrays; c is live.
        let s = fmi!("fmi2GetInteger", unsafe { ffi::fmi2GetInteger(c, &vr, 1, &mut v) });
        (s == OK).then_some(v)
    };
    item("valve.model") == Some(5) && item("valve.pilot.drive") == Some(1)
}

/// The step size `h` [s] within the input's PWM budget (0: skip the step).
fn pwm_budgeted(w: &mut World, c: Component, h: f64) -> f64 {
    if h.is_nan() || h <= 0.0 || !switching_pwm(c) {
        return h;
    }
    let left = (PWM_TIME_BUDGET - w.pwm_time).max(0.0);
    let h = h.min(left);
    w.pwm_time += h;
    h
}

/// Which component a call goes to: a slot (NULL when that slot is empty), NULL, or foreign.
#[derive(Debug)]
enum Target {
    Slot(usize),
    Null,
    Foreign,
}

impl Target {
    fn pick(g: &mut Gen) -> Target {
        match g.below(32) {
            0 | 1 => Target::Null,
            2 => Target::Foreign,
            n => Target::Slot(n % N_COMPONENTS),
        }
    }
    fn ptr(&self, w: &mut World) -> Component {
        match self {
            Target::Slot(i) => w.comps[*i].c,
            Target::Null => null_mut(),
            Target::Foreign => w.foreign_ptr(),
        }
    }
    /// The live slot this call reaches, if any.
    fn live(&self, w: &World) -> Option<usize> {
        match self {
            Target::Slot(i) if !w.comps[*i].c.is_null() => Some(*i),
            _ => None,
        }
    }
}

/// Reads lastSuccessfulTime into the slot's tracked time, where the instance's state allows.
fn refresh_time(w: &mut World, i: usize) {
    let c = w.comps[i].c;
    let mut t = f64::NAN;
    let s = st(
        "fmi2GetRealStatus",
        fmi!("fmi2GetRealStatus", ffi::fmi2GetRealStatus(c, 2, &mut t)),
    );
    if s == OK {
        assert!(t.is_finite(), "fmi2GetRealStatus(lastSuccessfulTime) = {t}");
        w.comps[i].t = t;
    }
}

fn instantiate(g: &mut Gen, w: &mut World) {
    let i = g.below(N_COMPONENTS);
    if !w.comps[i].c.is_null() {
        // SAFETY: a live component of this harness.
        fmi!("fmi2FreeInstance", unsafe { ffi::fmi2FreeInstance(w.comps[i].c) });
        w.comps[i] = EMPTY;
    }
    let token = INSTANTIATION_TOKEN.as_bytes();
    let mut valid = true;
    // Heap copies dropped right after the call: AddressSanitizer catches an FMU that keeps them.
    let name: Option<Vec<u8>> = match g.below(16) {
        0 => {
            valid = false;
            None
        }
        1 => Some(b"\xff\xfe not UTF-8\0".to_vec()),
        2 => Some(b"\0".to_vec()),
        3 => Some(b"%s%n%x%p %d\0".to_vec()),
        4 => Some(g.c_string(64)),
        _ => Some(format!("servo{i}\0").into_bytes()),
    };
    if let Some(n) = &name {
        valid &= std::str::from_utf8(&n[..n.len() - 1]).is_ok();
    }
    let guid: Option<Vec<u8>> = match g.below(16) {
        0 => None,
        1 => Some(b"{00000000-0000-0000-0000-000000000000}\0".to_vec()),
        2 => Some(b"\0".to_vec()),
        3 => Some([&token[..token.len() - 1], b"\0"].concat()),
        4 => Some([token, b"x\0"].concat()),
        5 => Some(g.c_string(48)),
        6 => {
            // One flipped character.
            let mut v = [token, b"\0"].concat();
            let k = g.below(token.len());
            v[k] ^= 1 << g.below(7);
            Some(v)
        }
        _ => Some([token, b"\0"].concat()),
    };
    valid &= guid.as_deref().is_some_and(|g| &g[..g.len() - 1] == token);
    let fmu_type: c_int = match g.below(16) {
        0 => 0,
        1 => 2,
        2 => g.u32() as c_int,
        _ => 1,
    };
    // fmi2ModelExchange (0) or fmi2CoSimulation (1).
    valid &= fmu_type == 0 || fmu_type == 1;
    let resource: Option<Vec<u8>> = match g.below(10) {
        0 => None,
        1 => Some(b"file:///tmp/Servo%20Cylinder/resources\0".to_vec()),
        2 => Some(b"file://elsewhere/x\0".to_vec()),
        3 => Some(b"file:///bad%zz%\0".to_vec()),
        4 => Some(b"file:%\0".to_vec()),
        5 => Some(b"http://host/r\0".to_vec()),
        6 | 7 => {
            let mut v = b"file://".to_vec();
            v.extend(g.c_string(40));
            Some(v)
        }
        _ => Some(g.c_string(40)),
    };
    let cbs: Option<Box<Callbacks>> = match g.below(16) {
        0 => {
            valid = false;
            None
        }
        k => Some(Box::new(Callbacks {
            logger: if k == 1 { None } else { Some(logger) },
            allocate: g.bool().then_some(allocate as extern "C" fn(usize, usize) -> *mut c_void),
            free: g.bool().then_some(free_memory as extern "C" fn(*mut c_void)),
            step_finished: g
                .one_in(4)
                .then_some(step_finished as extern "C" fn(*mut c_void, c_int)),
            env: if g.one_in(8) { null_mut() } else { env_ptr() },
        })),
    };
    let visible = g.u8() as c_int % 3;
    let logging_on = if g.one_in(8) { g.u32() as c_int } else { g.bool() as c_int };
    let show = |v: &Option<Vec<u8>>| v.as_ref().map(|v| String::from_utf8_lossy(&v[..v.len() - 1]).into_owned());
    trace!(
        "fmi2Instantiate into slot {i}: name {:?}, fmuType {fmu_type}, guid {:?}, resource {:?}, callbacks {}, logger {}, visible {visible}, loggingOn {logging_on}",
        show(&name),
        show(&guid),
        show(&resource),
        if cbs.is_some() { "given" } else { "NULL" },
        cbs.as_ref().is_some_and(|c| c.logger.is_some())
    );
    let p = |v: &Option<Vec<u8>>| v.as_ref().map_or(null(), |v| v.as_ptr() as *const c_char);
    let f = cbs
        .as_ref()
        .map_or(null(), |b| &**b as *const Callbacks as *const CallbackFunctions);
    // SAFETY: NUL-terminated strings or NULL; a callback struct of the FMU's layout or NULL.
    let c = fmi!("fmi2Instantiate", unsafe {
        ffi::fmi2Instantiate(p(&name), fmu_type, p(&guid), p(&resource), f, visible, logging_on)
    });
    drop((name, guid, resource, cbs));
    assert_eq!(
        !c.is_null(),
        valid,
        "fmi2Instantiate returned {c:?} for arguments that are {}",
        if valid { "valid" } else { "invalid" }
    );
    w.comps[i] = Slot { c, t: 0.0 };
}

fn free_instance(g: &mut Gen, w: &mut World) {
    match g.below(8) {
        0 => fmi!("fmi2FreeInstance", unsafe { ffi::fmi2FreeInstance(null_mut()) }),
        1 => {
            let f = w.foreign_ptr();
            fmi!("fmi2FreeInstance", unsafe { ffi::fmi2FreeInstance(f) })
        }
        _ => {
            let i = g.below(N_COMPONENTS);
            // SAFETY: live or NULL.
            fmi!("fmi2FreeInstance", unsafe { ffi::fmi2FreeInstance(w.comps[i].c) });
            w.comps[i] = EMPTY;
        }
    }
}

fn setup(g: &mut Gen, w: &mut World, tgt: &Target) -> c_int {
    let c = tgt.ptr(w);
    let tol_def = if g.one_in(4) { 0 } else { 1 + (g.u8() as c_int & 1) * 6 };
    let tol = g.tolerance();
    let start = g.start_time();
    let stop_def = if g.bool() { 0 } else { 1 };
    let stop = g.stop_time(start);
    trace!("fmi2SetupExperiment({tgt:?}, toleranceDefined {tol_def}, tolerance {tol:e}, start {start:e}, stopDefined {stop_def}, stop {stop:e})");
    let s = st(
        "fmi2SetupExperiment",
        fmi!(
            "fmi2SetupExperiment",
            ffi::fmi2SetupExperiment(c, tol_def, tol, start, stop_def, stop)
        ),
    );
    if s == OK {
        if let Some(i) = tgt.live(w) {
            w.comps[i].t = start;
        }
    }
    s
}

fn exit_init(w: &mut World, tgt: &Target) -> c_int {
    let c = tgt.ptr(w);
    let s = st(
        "fmi2ExitInitializationMode",
        fmi!("fmi2ExitInitializationMode", ffi::fmi2ExitInitializationMode(c)),
    );
    if s == OK {
        if let Some(i) = tgt.live(w) {
            refresh_time(w, i);
        }
    }
    s
}

/// vr and value arrays with the pointer variants of FMI's calling convention.
struct Arrays {
    vrs: Vec<u32>,
    nvr: usize,
    vr_null: bool,
    value_null: bool,
}

impl Arrays {
    fn gen(g: &mut Gen, all: bool) -> Arrays {
        let n = if all && g.one_in(4) {
            VARIABLES.len() + 2
        } else {
            g.below(MAX_NVR + 1)
        };
        let vrs: Vec<u32> = if all && g.one_in(6) {
            (0..VARIABLES.len() as u32).collect()
        } else {
            (0..n).map(|_| g.vr()).collect()
        };
        let nvr = vrs.len();
        let (vr_null, value_null) = match g.below(16) {
            0 => (true, false),
            1 => (false, true),
            2 => (true, true),
            _ => (false, false),
        };
        Arrays {
            vrs,
            nvr,
            vr_null,
            value_null,
        }
    }
    fn vr_ptr(&self) -> *const u32 {
        if self.vr_null {
            null()
        } else {
            self.vrs.as_ptr()
        }
    }
}

fn set_real(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let a = Arrays::gen(g, false);
    let values: Vec<f64> = a.vrs.clone().into_iter().map(|vr| g.real_for(vr)).collect();
    let vp = if a.value_null { null() } else { values.as_ptr() };
    trace!("fmi2SetReal({tgt:?}, vr {:?}{}, nvr {}, values {:?}{})", a.vrs, if a.vr_null { " as NULL" } else { "" }, a.nvr, values, if a.value_null { " as NULL" } else { "" });
    // SAFETY: each non-NULL array holds nvr elements.
    st(
        "fmi2SetReal",
        fmi!("fmi2SetReal", unsafe { ffi::fmi2SetReal(c, a.vr_ptr(), a.nvr, vp) }),
    );
}

fn get_real(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let a = Arrays::gen(g, true);
    get_real_checked(c, &a);
}

fn get_real_checked(c: Component, a: &Arrays) -> c_int {
    let mut values = vec![f64::NAN; a.nvr];
    trace!("fmi2GetReal(vr {:?}{}, nvr {}{})", a.vrs, if a.vr_null { " as NULL" } else { "" }, a.nvr, if a.value_null { ", value NULL" } else { "" });
    let vp = if a.value_null {
        null_mut()
    } else {
        values.as_mut_ptr()
    };
    // SAFETY: each non-NULL array holds nvr elements.
    let s = st(
        "fmi2GetReal",
        fmi!("fmi2GetReal", unsafe { ffi::fmi2GetReal(c, a.vr_ptr(), a.nvr, vp) }),
    );
    if s == OK && !a.value_null {
        for (&vr, &v) in a.vrs.iter().zip(&values) {
            let name = VARIABLES.get(vr as usize).map_or("?", |v| v.name);
            assert!(
                v.is_finite(),
                "fmi2GetReal returned fmi2OK with {name} (vr {vr}) = {v}"
            );
        }
    }
    s
}

fn outputs_arrays() -> Arrays {
    let vrs: Vec<u32> = VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| v.vr)
        .collect();
    Arrays {
        nvr: vrs.len(),
        vrs,
        vr_null: false,
        value_null: false,
    }
}

/// fmi2Get/SetInteger on the enumeration parameters.
fn integers(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let n = g.below(MAX_NVR / 2 + 1);
    let vrs: Vec<u32> = (0..n).map(|_| g.int_vr()).collect();
    let (vr_null, value_null) = match g.below(16) {
        0 => (true, false),
        1 => (false, true),
        2 => (true, true),
        _ => (false, false),
    };
    let vp = if vr_null { null() } else { vrs.as_ptr() };
    if g.bool() {
        let values: Vec<c_int> = vrs.clone().into_iter().map(|vr| g.int_for(vr)).collect();
        trace!("fmi2SetInteger({tgt:?}, vr {vrs:?}, values {values:?}, vr NULL {vr_null}, value NULL {value_null})");
        let p = if value_null { null() } else { values.as_ptr() };
        // SAFETY: each non-NULL array holds n elements.
        st(
            "fmi2SetInteger",
            fmi!("fmi2SetInteger", unsafe { ffi::fmi2SetInteger(c, vp, n, p) }),
        );
    } else {
        let mut values = vec![c_int::MIN; n];
        trace!("fmi2GetInteger({tgt:?}, vr {vrs:?}, vr NULL {vr_null}, value NULL {value_null})");
        let p = if value_null { null_mut() } else { values.as_mut_ptr() };
        // SAFETY: each non-NULL array holds n elements.
        let s = st(
            "fmi2GetInteger",
            fmi!("fmi2GetInteger", unsafe { ffi::fmi2GetInteger(c, vp, n, p) }),
        );
        if s == OK && !value_null {
            for (&vr, &v) in vrs.iter().zip(&values) {
                let e = ENUMS.get(vr as usize);
                assert!(e.is_some(), "fmi2GetInteger returned fmi2OK for unknown vr {vr}");
                let items = e.map_or(0, |e| e.items.len()) as c_int;
                assert!(
                    (1..=items).contains(&v),
                    "fmi2GetInteger returned fmi2OK with {} (vr {vr}) = {v}, not an item 1..={items}",
                    e.map_or("?", |e| e.name)
                );
            }
        }
    }
}

/// fmi2Get/SetBoolean, String: this FMU has none; all must be refused cleanly.
fn other_types(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let a = Arrays::gen(g, false);
    let n = a.nvr.max(1);
    let mut ints = vec![0 as c_int; n];
    let strs_in: Vec<*const c_char> = (0..n)
        .map(|k| if k % 3 == 2 { null() } else { c"text".as_ptr() })
        .collect();
    let mut strs_out: Vec<*const c_char> = vec![null(); n];
    let vr = a.vr_ptr();
    let nvr = a.nvr;
    let vn = a.value_null;
    let ip = if vn { null_mut() } else { ints.as_mut_ptr() };
    let sp_in = if vn { null() } else { strs_in.as_ptr() };
    let sp_out = if vn { null_mut() } else { strs_out.as_mut_ptr() };
    // SAFETY: each non-NULL array holds nvr elements.
    let (name, s) = unsafe {
        match g.below(4) {
            0 => ("fmi2GetBoolean", fmi!("fmi2GetBoolean", ffi::fmi2GetBoolean(c, vr, nvr, ip))),
            1 => ("fmi2GetString", fmi!("fmi2GetString", ffi::fmi2GetString(c, vr, nvr, sp_out))),
            2 => ("fmi2SetBoolean", fmi!("fmi2SetBoolean", ffi::fmi2SetBoolean(c, vr, nvr, ip))),
            _ => ("fmi2SetString", fmi!("fmi2SetString", ffi::fmi2SetString(c, vr, nvr, sp_in))),
        }
    };
    st(name, s);
    if nvr > 0 {
        assert_ne!(s, OK, "{name} accepted {nvr} value references of a type the FMU has none of");
    }
}

fn do_step(g: &mut Gen, w: &mut World, tgt: &Target) -> c_int {
    let c = tgt.ptr(w);
    let tracked = tgt.live(w).map_or(0.0, |i| w.comps[i].t);
    let h = g.step_size(tracked);
    let t = match g.below(32) {
        0 => tracked * (1.0 + 1e-13) + 1e-15,
        1 => tracked + h,
        2 => tracked - h,
        3 => g.any_f64(),
        _ => tracked,
    };
    let no_set_prior = g.u8() as c_int % 3;
    let h = if tgt.live(w).is_some() { pwm_budgeted(w, c, h) } else { h };
    if h == 0.0 && tgt.live(w).is_some() {
        trace!("fmi2DoStep skipped: the PWM time budget is spent");
        return OK;
    }
    trace!("fmi2DoStep({tgt:?}, t {t:e}, h {h:e}) [tracked t {tracked:e}]");
    let s = st(
        "fmi2DoStep",
        fmi!("fmi2DoStep", ffi::fmi2DoStep(c, t, h, no_set_prior)),
    );
    if let Some(i) = tgt.live(w) {
        if s == OK {
            let mut last = f64::NAN;
            let q = st(
                "fmi2GetRealStatus",
                fmi!("fmi2GetRealStatus", ffi::fmi2GetRealStatus(c, 2, &mut last)),
            );
            assert_eq!(q, OK, "fmi2GetRealStatus refused after a successful fmi2DoStep");
            assert!(
                last == t + h,
                "after fmi2DoStep(t = {t:e}, h = {h:e}) returned fmi2OK, lastSuccessfulTime = {last:e}, not t + h = {:e}",
                t + h
            );
            assert!(last.is_finite(), "fmi2DoStep(t = {t:e}, h = {h:e}) returned fmi2OK at time {last}");
            w.comps[i].t = last;
        } else if s == DISCARD {
            refresh_time(w, i);
        }
    }
    s
}

/// A few consistent steps in a row, then the outputs.
fn run(g: &mut Gen, w: &mut World, tgt: &Target) {
    let Some(i) = tgt.live(w) else { return };
    let n = 1 + g.below(16);
    let h = H_SMALL[g.below(H_SMALL.len())];
    let c = w.comps[i].c;
    trace!("run: {n} steps of h {h:e} on slot {i} from tracked t {:e}", w.comps[i].t);
    for _ in 0..n {
        let t = w.comps[i].t;
        let h = pwm_budgeted(w, c, h);
        if h == 0.0 {
            break;
        }
        let s = st("fmi2DoStep", fmi!("fmi2DoStep", ffi::fmi2DoStep(c, t, h, 1)));
        if s != OK {
            if s == DISCARD {
                refresh_time(w, i);
            }
            break;
        }
        w.comps[i].t = t + h;
    }
    get_real_checked(c, &outputs_arrays());
}

/// Setup, initialization with a few parameters, exit: reaches stepping quickly.
fn ready(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    if setup(g, w, tgt) != OK {
        return;
    }
    st(
        "fmi2EnterInitializationMode",
        fmi!("fmi2EnterInitializationMode", ffi::fmi2EnterInitializationMode(c)),
    );
    for _ in 0..g.below(4) {
        let vr = g.below(VARIABLES.len()) as u32;
        let v = g.real_for(vr);
        trace!("  fmi2SetReal(vr {vr} = {}, {v:e})", VARIABLES[vr as usize].name);
        // SAFETY: one-element arrays.
        st(
            "fmi2SetReal",
            fmi!("fmi2SetReal", unsafe { ffi::fmi2SetReal(c, &vr, 1, &v) }),
        );
    }
    if g.one_in(3) && !ENUMS.is_empty() {
        let vr = g.below(ENUMS.len()) as u32;
        let v = g.int_for(vr);
        trace!("  fmi2SetInteger(vr {vr}, {v})");
        // SAFETY: one-element arrays.
        st(
            "fmi2SetInteger",
            fmi!("fmi2SetInteger", unsafe { ffi::fmi2SetInteger(c, &vr, 1, &v) }),
        );
    }
    exit_init(w, tgt);
}

/// A pointer to an FMUstate variable: a state slot, or a local holding NULL/foreign, or NULL.
#[derive(Debug)]
enum StateRef {
    Slot(usize),
    Null,
    Foreign,
}

impl StateRef {
    fn pick(g: &mut Gen) -> StateRef {
        match g.below(32) {
            0 => StateRef::Null,
            1 => StateRef::Foreign,
            n => StateRef::Slot(n % N_STATES),
        }
    }
}

fn get_state(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let which = StateRef::pick(g);
    trace!("fmi2GetFMUstate({tgt:?}, {which:?})");
    match which {
        StateRef::Slot(k) => {
            let before = w.states[k];
            // SAFETY: the slot holds NULL or a live state.
            let s = st(
                "fmi2GetFMUstate",
                fmi!("fmi2GetFMUstate", unsafe { ffi::fmi2GetFMUstate(c, &mut w.states[k]) }),
            );
            if tgt.live(w).is_some() {
                assert_eq!(s, OK, "fmi2GetFMUstate refused (it is allowed in every state)");
            }
            if s == OK {
                assert!(!w.states[k].is_null(), "fmi2GetFMUstate: fmi2OK but no state");
                if !before.is_null() {
                    assert_eq!(before, w.states[k], "fmi2GetFMUstate did not update in place");
                }
            } else {
                assert_eq!(before, w.states[k], "a refused fmi2GetFMUstate changed *FMUstate");
            }
        }
        StateRef::Null => {
            st(
                "fmi2GetFMUstate",
                fmi!("fmi2GetFMUstate", unsafe { ffi::fmi2GetFMUstate(c, null_mut()) }),
            );
        }
        StateRef::Foreign => {
            let f = w.foreign_ptr();
            let mut p = f;
            let s = st(
                "fmi2GetFMUstate",
                fmi!("fmi2GetFMUstate", unsafe { ffi::fmi2GetFMUstate(c, &mut p) }),
            );
            assert!(s != OK, "fmi2GetFMUstate accepted a foreign *FMUstate");
            assert_eq!(p, f, "fmi2GetFMUstate overwrote a foreign *FMUstate");
        }
    }
}

/// A state value to pass (not a pointer to a variable): a slot's, NULL or foreign.
fn state_value(g: &mut Gen, w: &mut World) -> (FmuState, bool) {
    match StateRef::pick(g) {
        StateRef::Slot(k) => (w.states[k], !w.states[k].is_null()),
        StateRef::Null => (null_mut(), false),
        StateRef::Foreign => (w.foreign_ptr(), false),
    }
}

fn set_state(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let (s_ptr, live_state) = state_value(g, w);
    trace!("fmi2SetFMUstate({tgt:?}, {s_ptr:?}, live {live_state})");
    let s = st(
        "fmi2SetFMUstate",
        fmi!("fmi2SetFMUstate", ffi::fmi2SetFMUstate(c, s_ptr)),
    );
    if let Some(i) = tgt.live(w) {
        if live_state {
            assert_eq!(s, OK, "fmi2SetFMUstate refused a state this FMU made");
        } else {
            assert_ne!(s, OK, "fmi2SetFMUstate accepted NULL or a foreign state");
        }
        if s == OK {
            refresh_time(w, i);
        }
    }
}

fn free_state(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    match StateRef::pick(g) {
        StateRef::Slot(k) => {
            let before = w.states[k];
            // SAFETY: the slot holds NULL or a live state.
            let s = st(
                "fmi2FreeFMUstate",
                fmi!("fmi2FreeFMUstate", unsafe { ffi::fmi2FreeFMUstate(c, &mut w.states[k]) }),
            );
            if s == OK {
                assert!(w.states[k].is_null(), "fmi2FreeFMUstate: fmi2OK but *FMUstate not NULL");
            } else {
                assert_eq!(before, w.states[k], "a refused fmi2FreeFMUstate changed *FMUstate");
            }
            if tgt.live(w).is_some() {
                assert_eq!(s, OK, "fmi2FreeFMUstate refused NULL or a state of this FMU");
            }
        }
        StateRef::Null => {
            st(
                "fmi2FreeFMUstate",
                fmi!("fmi2FreeFMUstate", unsafe { ffi::fmi2FreeFMUstate(c, null_mut()) }),
            );
        }
        StateRef::Foreign => {
            let f = w.foreign_ptr();
            let mut p = f;
            let s = st(
                "fmi2FreeFMUstate",
                fmi!("fmi2FreeFMUstate", unsafe { ffi::fmi2FreeFMUstate(c, &mut p) }),
            );
            assert!(s != OK, "fmi2FreeFMUstate accepted a foreign state");
            assert_eq!(p, f);
        }
    }
}

fn serialize(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let (s_ptr, live_state) = state_value(g, w);
    let live = tgt.live(w).is_some() && live_state;
    let mut size = usize::MAX;
    let q = if g.one_in(16) {
        st(
            "fmi2SerializedFMUstateSize",
            fmi!("fmi2SerializedFMUstateSize", unsafe {
                ffi::fmi2SerializedFMUstateSize(c, s_ptr, null_mut())
            }),
        )
    } else {
        st(
            "fmi2SerializedFMUstateSize",
            fmi!("fmi2SerializedFMUstateSize", unsafe {
                ffi::fmi2SerializedFMUstateSize(c, s_ptr, &mut size)
            }),
        )
    };
    if live && size != usize::MAX {
        assert_eq!(q, OK, "fmi2SerializedFMUstateSize refused a state of this FMU");
    }
    if q != OK {
        return;
    }
    assert!(size > 0 && size < 1 << 20, "fmi2SerializedFMUstateSize = {size}");
    let (len, exact) = match g.below(8) {
        0 => (size - 1, false),
        1 => (size + 1 + g.below(32), true),
        2 => (0, false),
        _ => (size, true),
    };
    let mut buf = vec![0x5au8; len];
    let null_buf = g.one_in(16);
    let bp = if null_buf {
        null_mut()
    } else {
        buf.as_mut_ptr() as *mut c_char
    };
    // SAFETY: the buffer holds len bytes (or is NULL).
    let s = st(
        "fmi2SerializeFMUstate",
        fmi!("fmi2SerializeFMUstate", unsafe {
            ffi::fmi2SerializeFMUstate(c, s_ptr, bp, len)
        }),
    );
    if exact && !null_buf && live {
        assert_eq!(s, OK, "fmi2SerializeFMUstate refused a big enough buffer");
    }
    if !exact || null_buf {
        assert_ne!(s, OK, "fmi2SerializeFMUstate accepted a buffer too small or NULL");
    }
    if s == OK {
        buf.truncate(size);
        trace!("  serialized: {}", buf.iter().map(|b| format!("{b:02x}")).collect::<String>());
        let k = g.below(N_BLOBS);
        w.blobs[k] = Some(buf);
    }
}

/// Overwrites `v` at byte `at` (clipped) and returns whether anything changed.
fn put(buf: &mut [u8], at: usize, v: &[u8]) {
    if buf.is_empty() {
        return;
    }
    let at = at % buf.len();
    let n = v.len().min(buf.len() - at);
    buf[at..at + n].copy_from_slice(&v[..n]);
}

fn fix_checksum(buf: &mut [u8]) {
    if buf.len() >= 8 {
        let end = buf.len() - 8;
        let sum = fnv1a(&buf[..end]);
        buf[end..].copy_from_slice(&sum.to_le_bytes());
    }
}

fn deserialize(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let k = g.below(N_BLOBS);
    let (mut bytes, from_fmu) = match &w.blobs[k] {
        Some(b) if !g.one_in(8) => (b.clone(), true),
        _ => (g.bytes(512), false),
    };
    let mut pristine = from_fmu;
    trace!("deserialize from {} blob {k} of {} bytes", if from_fmu { "serialized" } else { "input" }, bytes.len());
    // Up to three mutations; several keep the envelope valid by fixing the checksum.
    for _ in 0..g.below(4) {
        pristine = false;
        let n = bytes.len().max(1);
        let m = g.below(10);
        trace!("  mutation {m} on {} bytes", bytes.len());
        match m {
            0 => {
                let at = g.u16() as usize % n;
                if let Some(b) = bytes.get_mut(at) {
                    *b ^= 1 << g.below(8);
                }
            }
            1 => {
                let keep = g.u16() as usize % n;
                bytes.truncate(keep);
            }
            2 => {
                let extra = g.bytes(64);
                bytes.extend(extra);
            }
            3 => {
                let at = g.u16() as usize;
                let r = g.bytes(16);
                put(&mut bytes, at, &r);
            }
            4 | 5 => {
                // A number in the payload, at any offset, then a valid checksum.
                let at = g.u16() as usize;
                let v = g.any_f64();
                trace!("  f64 {v:e} at {}", at % bytes.len().max(1));
                put(&mut bytes, at, &v.to_le_bytes());
                fix_checksum(&mut bytes);
            }
            6 | 7 => {
                // A byte (a flag, a phase, a mode, a length), then a valid checksum.
                let at = g.u16() as usize;
                let b = g.u8();
                trace!("  byte {b} at {}", at % bytes.len().max(1));
                put(&mut bytes, at, &[b]);
                fix_checksum(&mut bytes);
            }
            8 => {
                let at = g.u16() as usize;
                let v = g.u32();
                put(&mut bytes, at, &v.to_le_bytes());
                fix_checksum(&mut bytes);
            }
            _ => {
                bytes.reverse();
            }
        }
    }
    let size = if g.one_in(32) { 0 } else { bytes.len() };
    let null_bytes = g.one_in(32);
    let bp = if null_bytes {
        null()
    } else {
        bytes.as_ptr() as *const c_char
    };
    let slot = g.below(N_STATES);
    let null_out = g.one_in(32);
    let mut p = w.states[slot];
    let before = p;
    // SAFETY: bytes holds `size` bytes (or is NULL); p is a live state or NULL.
    let s = st(
        "fmi2DeSerializeFMUstate",
        fmi!("fmi2DeSerializeFMUstate", unsafe {
            ffi::fmi2DeSerializeFMUstate(c, bp, size, if null_out { null_mut() } else { &mut p })
        }),
    );
    if tgt.live(w).is_some()
        && pristine
        && !null_bytes
        && !null_out
        && size == bytes.len()
    {
        assert_eq!(
            s, OK,
            "fmi2DeSerializeFMUstate refused an unmodified serialization of this FMU"
        );
    }
    if s == OK {
        assert!(!p.is_null(), "fmi2DeSerializeFMUstate: fmi2OK but no state");
        if !before.is_null() && before != p {
            w.orphans.push(before);
        }
        w.states[slot] = p;
    } else {
        assert_eq!(p, before, "a refused fmi2DeSerializeFMUstate changed *FMUstate");
    }
}

fn status_query(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let kind = match g.below(8) {
        0 => g.u32() as c_int,
        k => (k as c_int) - 2, // -1..=5
    };
    let null_value = g.one_in(16);
    match g.below(5) {
        0 => {
            let mut v: c_int = -7;
            let p = if null_value { null_mut() } else { &mut v as *mut c_int };
            let s = st("fmi2GetStatus", fmi!("fmi2GetStatus", ffi::fmi2GetStatus(c, kind, p)));
            if s == OK {
                assert!((0..=4).contains(&v), "fmi2GetStatus gave {v}");
            }
        }
        1 => {
            let mut v = f64::NAN;
            let p = if null_value { null_mut() } else { &mut v as *mut f64 };
            let s = st(
                "fmi2GetRealStatus",
                fmi!("fmi2GetRealStatus", ffi::fmi2GetRealStatus(c, kind, p)),
            );
            if s == OK {
                assert!(v.is_finite(), "fmi2GetRealStatus gave {v}");
            }
        }
        2 => {
            let mut v: c_int = -7;
            let p = if null_value { null_mut() } else { &mut v as *mut c_int };
            st(
                "fmi2GetIntegerStatus",
                fmi!("fmi2GetIntegerStatus", ffi::fmi2GetIntegerStatus(c, kind, p)),
            );
        }
        3 => {
            let mut v: c_int = -7;
            let p = if null_value { null_mut() } else { &mut v as *mut c_int };
            let s = st(
                "fmi2GetBooleanStatus",
                fmi!("fmi2GetBooleanStatus", ffi::fmi2GetBooleanStatus(c, kind, p)),
            );
            if s == OK {
                assert!(v == 0 || v == 1, "fmi2GetBooleanStatus gave {v}");
            }
        }
        _ => {
            let mut v: *const c_char = null();
            let p = if null_value { null_mut() } else { &mut v as *mut *const c_char };
            let s = st(
                "fmi2GetStringStatus",
                fmi!("fmi2GetStringStatus", ffi::fmi2GetStringStatus(c, kind, p)),
            );
            if s == OK && !v.is_null() {
                // SAFETY: a string the FMU returned.
                let _ = unsafe { CStr::from_ptr(v) }.to_bytes().len();
            }
        }
    }
}

const CATEGORIES: [&CStr; 10] = [
    c"logEvents",
    c"logStatusWarning",
    c"logStatusDiscard",
    c"logStatusError",
    c"logStatusFatal",
    c"logAll",
    c"noSuchCategory",
    c"",
    c"logevents",
    c"\xff\xfe",
];

fn debug_logging(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let on = if g.one_in(8) { g.u32() as c_int } else { g.bool() as c_int };
    let n = g.below(8);
    let cats: Vec<*const c_char> = (0..n)
        .map(|_| match g.below(16) {
            0 => null(),
            k => CATEGORIES[(k as usize) % 10].as_ptr(),
        })
        .collect();
    let p = if g.one_in(16) { null() } else { cats.as_ptr() };
    // SAFETY: n C strings (or NULLs) or a NULL array.
    st(
        "fmi2SetDebugLogging",
        fmi!("fmi2SetDebugLogging", unsafe { ffi::fmi2SetDebugLogging(c, on, n, p) }),
    );
}

/// fmi2SetRealInputDerivatives / fmi2GetRealOutputDerivatives.
fn derivatives(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let set = g.bool();
    let wanted = if set { Causality::Input } else { Causality::Output };
    let of_kind: Vec<u32> = VARIABLES
        .iter()
        .filter(|v| v.causality == wanted)
        .map(|v| v.vr)
        .collect();
    let n = g.below(MAX_NVR / 2 + 1);
    let vrs: Vec<u32> = (0..n)
        .map(|_| {
            if of_kind.is_empty() || g.one_in(8) {
                g.vr()
            } else {
                of_kind[g.below(of_kind.len())]
            }
        })
        .collect();
    let orders: Vec<c_int> = (0..n)
        .map(|_| match g.below(16) {
            0 => 0,
            1 => 2,
            2 => -1,
            3 => g.u32() as c_int,
            _ => 1,
        })
        .collect();
    let (vr_null, order_null, value_null) = match g.below(16) {
        0 => (true, false, false),
        1 => (false, true, false),
        2 => (false, false, true),
        _ => (false, false, false),
    };
    let vp = if vr_null { null() } else { vrs.as_ptr() };
    let op = if order_null { null() } else { orders.as_ptr() };
    if set {
        let values: Vec<f64> = (0..n)
            .map(|_| if g.bool() { MODERATE[g.below(MODERATE.len())] } else { g.any_f64() })
            .collect();
        trace!("fmi2SetRealInputDerivatives({tgt:?}, vr {vrs:?}, order {orders:?}, values {values:?})");
        let p = if value_null { null() } else { values.as_ptr() };
        // SAFETY: each non-NULL array holds n elements.
        st(
            "fmi2SetRealInputDerivatives",
            fmi!("fmi2SetRealInputDerivatives", unsafe {
                ffi::fmi2SetRealInputDerivatives(c, vp, n, op, p)
            }),
        );
    } else {
        let mut values = vec![f64::NAN; n];
        trace!("fmi2GetRealOutputDerivatives({tgt:?}, vr {vrs:?}, order {orders:?})");
        let p = if value_null { null_mut() } else { values.as_mut_ptr() };
        // SAFETY: each non-NULL array holds n elements.
        let s = st(
            "fmi2GetRealOutputDerivatives",
            fmi!("fmi2GetRealOutputDerivatives", unsafe {
                ffi::fmi2GetRealOutputDerivatives(c, vp, n, op, p)
            }),
        );
        if s == OK && !value_null {
            for (&vr, &v) in vrs.iter().zip(&values) {
                assert!(
                    v.is_finite(),
                    "fmi2GetRealOutputDerivatives returned fmi2OK with d(vr {vr})/dt = {v}"
                );
            }
        }
    }
}

fn unsupported(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let vr = [4u32, 5];
    let dv = [1.0f64, 2.0];
    let mut out = [0.0f64; 2];
    let s = if g.bool() {
        fmi!("fmi2GetDirectionalDerivative", unsafe {
            ffi::fmi2GetDirectionalDerivative(
                c,
                vr.as_ptr(),
                2,
                vr.as_ptr(),
                2,
                dv.as_ptr(),
                out.as_mut_ptr(),
            )
        })
    } else {
        fmi!("fmi2CancelStep", unsafe { ffi::fmi2CancelStep(c) })
    };
    st("unsupported function", s);
    assert_ne!(s, OK, "an unsupported function returned fmi2OK");
}

/// The array length a model-exchange call passes: mostly right, sometimes off by one or 0.
fn me_len(g: &mut Gen, n: usize) -> usize {
    match g.below(16) {
        0 => 0,
        1 => n + 1,
        2 => n.saturating_sub(1),
        _ => n,
    }
}

fn assert_finite(function: &str, s: c_int, values: &[f64]) {
    if s == OK {
        assert!(
            values.iter().all(|v| v.is_finite()),
            "{function} returned fmi2OK with a non-finite value: {values:?}"
        );
    }
}

/// One model-exchange call, or a forward-Euler step (get x, dx; set t, x) that moves an
/// instance along in continuous time; on a co-simulation instance all are refused.
fn model_exchange(g: &mut Gen, w: &mut World, tgt: &Target) {
    let c = tgt.ptr(w);
    let nx = STATES.len();
    let null_array = g.one_in(32);
    let mut buf = vec![f64::NAN; nx.max(N_INDICATORS) + 1];
    let out = |buf: &mut Vec<f64>| if null_array { null_mut() } else { buf.as_mut_ptr() };
    match g.below(12) {
        0 => {
            let t = if g.one_in(8) {
                g.any_f64()
            } else {
                tgt.live(w).map_or(0.0, |i| w.comps[i].t) + g.ratio() * 1e-3
            };
            trace!("fmi2SetTime({tgt:?}, {t:e})");
            st("fmi2SetTime", fmi!("fmi2SetTime", ffi::fmi2SetTime(c, t)));
        }
        1 => {
            let mut x = vec![0.0; nx + 1];
            // SAFETY: x holds nx + 1 elements.
            st("fmi2GetContinuousStates", fmi!("fmi2GetContinuousStates", unsafe {
                ffi::fmi2GetContinuousStates(c, x.as_mut_ptr(), nx)
            }));
            for v in x.iter_mut() {
                match g.below(8) {
                    0 => *v = g.any_f64(),
                    1 => *v *= 1.0 + 0.1 * (g.ratio() - 0.5),
                    _ => {}
                }
            }
            let n = me_len(g, nx);
            trace!("fmi2SetContinuousStates({tgt:?}, {x:?}, {n})");
            let p = if null_array { null() } else { x.as_ptr() };
            // SAFETY: p is NULL or holds nx + 1 elements.
            st("fmi2SetContinuousStates", fmi!("fmi2SetContinuousStates", unsafe {
                ffi::fmi2SetContinuousStates(c, p, n)
            }));
        }
        2 => {
            let n = me_len(g, nx);
            // SAFETY: buf holds more than n elements (or the pointer is NULL).
            let s = st("fmi2GetDerivatives", fmi!("fmi2GetDerivatives", unsafe {
                ffi::fmi2GetDerivatives(c, out(&mut buf), n)
            }));
            assert_finite("fmi2GetDerivatives", s, &buf[..n]);
        }
        3 => {
            let n = me_len(g, N_INDICATORS);
            // SAFETY: buf holds more than n elements (or the pointer is NULL).
            let s = st("fmi2GetEventIndicators", fmi!("fmi2GetEventIndicators", unsafe {
                ffi::fmi2GetEventIndicators(c, out(&mut buf), n)
            }));
            assert_finite("fmi2GetEventIndicators", s, &buf[..n]);
        }
        4 => {
            let n = me_len(g, nx);
            // SAFETY: buf holds more than n elements (or the pointer is NULL).
            let s = st("fmi2GetContinuousStates", fmi!("fmi2GetContinuousStates", unsafe {
                ffi::fmi2GetContinuousStates(c, out(&mut buf), n)
            }));
            assert_finite("fmi2GetContinuousStates", s, &buf[..n]);
        }
        5 => {
            let n = me_len(g, nx);
            // SAFETY: buf holds more than n elements (or the pointer is NULL).
            let s = st("fmi2GetNominalsOfContinuousStates", fmi!("fmi2GetNominalsOfContinuousStates", unsafe {
                ffi::fmi2GetNominalsOfContinuousStates(c, out(&mut buf), n)
            }));
            assert_finite("fmi2GetNominalsOfContinuousStates", s, &buf[..n]);
            if s == OK {
                assert!(buf[..n].iter().all(|&v| v > 0.0), "a nominal is not positive: {buf:?}");
            }
        }
        6 => {
            st("fmi2EnterEventMode", fmi!("fmi2EnterEventMode", ffi::fmi2EnterEventMode(c)));
        }
        7 => {
            let mut info = ffi::CEventInfo {
                new_discrete_states_needed: 7,
                terminate_simulation: 7,
                nominals_of_continuous_states_changed: 7,
                values_of_continuous_states_changed: 7,
                next_event_time_defined: 7,
                next_event_time: f64::NAN,
            };
            let p = if null_array { null_mut() } else { &mut info as *mut ffi::CEventInfo };
            // SAFETY: p is NULL or points to an fmi2EventInfo.
            let s = st("fmi2NewDiscreteStates", fmi!("fmi2NewDiscreteStates", unsafe {
                ffi::fmi2NewDiscreteStates(c, p)
            }));
            if s == OK {
                let i = &info;
                assert_eq!((i.new_discrete_states_needed, i.terminate_simulation, i.next_event_time_defined), (0, 0, 0));
                assert!(matches!(i.values_of_continuous_states_changed, 0 | 1));
            }
        }
        8 => {
            st("fmi2EnterContinuousTimeMode", fmi!("fmi2EnterContinuousTimeMode", ffi::fmi2EnterContinuousTimeMode(c)));
        }
        9 => {
            let (mut a, mut b) = (7, 7);
            let pa = if null_array { null_mut() } else { &mut a as *mut c_int };
            // SAFETY: pa is NULL or points to an fmi2Boolean; so does &mut b.
            let s = st("fmi2CompletedIntegratorStep", fmi!("fmi2CompletedIntegratorStep", unsafe {
                ffi::fmi2CompletedIntegratorStep(c, 1, pa, &mut b)
            }));
            if s == OK {
                assert_eq!((a, b), (0, 0));
            }
        }
        10 => {
            // Unknowns mostly derivatives and outputs, knowns mostly states and inputs.
            let pick = |g: &mut Gen, unknown: bool| -> u32 {
                match (g.below(4), unknown) {
                    (0, _) => g.vr(),
                    (1, true) => STATES[g.below(nx)].der_vr,
                    (_, true) => [4u32, 5, 6, 7, 8, 74][g.below(6)],
                    (1, false) => STATES[g.below(nx)].vr,
                    (_, false) => [0u32, 1, 2, 3, 72, 73][g.below(6)],
                }
            };
            let (nu, nk) = (g.below(5), g.below(5));
            let unknowns: Vec<u32> = (0..nu).map(|_| pick(g, true)).collect();
            let knowns: Vec<u32> = (0..nk).map(|_| pick(g, false)).collect();
            let seed: Vec<f64> = (0..nk)
                .map(|_| if g.one_in(8) { g.any_f64() } else { g.ratio() - 0.5 })
                .collect();
            let mut res = vec![f64::NAN; nu];
            trace!("fmi2GetDirectionalDerivative({tgt:?}, {unknowns:?}, {knowns:?}, {seed:?})");
            let rp = if null_array { null_mut() } else { res.as_mut_ptr() };
            // SAFETY: each array holds its count of elements (or is NULL).
            let s = st("fmi2GetDirectionalDerivative", fmi!("fmi2GetDirectionalDerivative", unsafe {
                ffi::fmi2GetDirectionalDerivative(c, unknowns.as_ptr(), nu, knowns.as_ptr(), nk, seed.as_ptr(), rp)
            }));
            assert_finite("fmi2GetDirectionalDerivative", s, &res);
        }
        _ => {
            // A forward-Euler step of a few microseconds.
            let (mut x, mut dx) = (vec![0.0; nx], vec![0.0; nx]);
            // SAFETY: both arrays hold nx elements.
            let ok = unsafe {
                st("fmi2GetContinuousStates", fmi!("fmi2GetContinuousStates", ffi::fmi2GetContinuousStates(c, x.as_mut_ptr(), nx))) == OK
                    && st("fmi2GetDerivatives", fmi!("fmi2GetDerivatives", ffi::fmi2GetDerivatives(c, dx.as_mut_ptr(), nx))) == OK
            };
            if let (true, Some(i)) = (ok, tgt.live(w)) {
                let h = [1e-6, 1e-5, 2e-5][g.below(3)];
                for (xi, d) in x.iter_mut().zip(&dx) {
                    *xi += h * d;
                }
                w.comps[i].t += h;
                let t = w.comps[i].t;
                st("fmi2SetTime", fmi!("fmi2SetTime", ffi::fmi2SetTime(c, t)));
                // SAFETY: x holds nx elements.
                st("fmi2SetContinuousStates", fmi!("fmi2SetContinuousStates", unsafe {
                    ffi::fmi2SetContinuousStates(c, x.as_ptr(), nx)
                }));
            }
        }
    }
}

fn versions() {
    // SAFETY: static C strings returned by the FMU.
    unsafe {
        let v = CStr::from_ptr(fmi!("fmi2GetVersion", ffi::fmi2GetVersion()));
        let p = CStr::from_ptr(fmi!("fmi2GetTypesPlatform", ffi::fmi2GetTypesPlatform()));
        assert_eq!(v.to_bytes(), b"2.0");
        assert_eq!(p.to_bytes(), b"default");
    }
}

/// Frees every state and every instance: nothing outlives an input.
fn cleanup(w: &mut World) {
    let mut states: Vec<FmuState> = w.states.iter().copied().filter(|p| !p.is_null()).collect();
    states.append(&mut w.orphans);
    w.states = [null_mut(); N_STATES];
    if !states.is_empty() {
        let mut temp: Component = null_mut();
        let c = match w.comps.iter().find(|s| !s.c.is_null()) {
            Some(s) => s.c,
            None => {
                let cb = Callbacks {
                    logger: None,
                    allocate: None,
                    free: None,
                    step_finished: None,
                    env: null_mut(),
                };
                let name = c"cleanup";
                let guid = std::ffi::CString::new(INSTANTIATION_TOKEN.as_str()).unwrap();
                // SAFETY: valid arguments.
                temp = fmi!("fmi2Instantiate", unsafe {
                    ffi::fmi2Instantiate(
                        name.as_ptr(),
                        1,
                        guid.as_ptr(),
                        null(),
                        &cb as *const Callbacks as *const CallbackFunctions,
                        0,
                        0,
                    )
                });
                assert!(!temp.is_null(), "fmi2Instantiate refused valid arguments");
                temp
            }
        };
        for mut p in states {
            // SAFETY: live states of this FMU.
            let s = st(
                "fmi2FreeFMUstate",
                fmi!("fmi2FreeFMUstate", unsafe { ffi::fmi2FreeFMUstate(c, &mut p) }),
            );
            assert_eq!(s, OK, "fmi2FreeFMUstate refused a live state");
            assert!(p.is_null());
        }
        if !temp.is_null() {
            fmi!("fmi2FreeInstance", unsafe { ffi::fmi2FreeInstance(temp) });
        }
    }
    for slot in w.comps.iter_mut() {
        if !slot.c.is_null() {
            // SAFETY: a live component.
            fmi!("fmi2FreeInstance", unsafe { ffi::fmi2FreeInstance(slot.c) });
            *slot = EMPTY;
        }
    }
}

fuzz_target!(|data: &[u8]| {
    install_hook();
    let mut g = Gen {
        u: Unstructured::new(data),
    };
    let mut w = World::new();
    for _ in 0..MAX_OPS {
        if g.done() {
            break;
        }
        let op = g.below(32);
        let tgt = Target::pick(&mut g);
        trace!("op {op} on {tgt:?}");
        match op {
            0 | 1 => instantiate(&mut g, &mut w),
            2 => free_instance(&mut g, &mut w),
            3 => {
                setup(&mut g, &mut w, &tgt);
            }
            4 => {
                let c = tgt.ptr(&mut w);
                st(
                    "fmi2EnterInitializationMode",
                    fmi!("fmi2EnterInitializationMode", ffi::fmi2EnterInitializationMode(c)),
                );
            }
            5 => {
                exit_init(&mut w, &tgt);
            }
            6 | 7 => set_real(&mut g, &mut w, &tgt),
            8 | 9 => get_real(&mut g, &mut w, &tgt),
            10 => {
                if g.bool() {
                    integers(&mut g, &mut w, &tgt)
                } else {
                    other_types(&mut g, &mut w, &tgt)
                }
            }
            11..=13 => {
                do_step(&mut g, &mut w, &tgt);
            }
            14 => run(&mut g, &mut w, &tgt),
            15 => ready(&mut g, &mut w, &tgt),
            16 => {
                let c = tgt.ptr(&mut w);
                st("fmi2Terminate", fmi!("fmi2Terminate", ffi::fmi2Terminate(c)));
            }
            17 => {
                let c = tgt.ptr(&mut w);
                let s = st("fmi2Reset", fmi!("fmi2Reset", ffi::fmi2Reset(c)));
                if let (OK, Some(i)) = (s, tgt.live(&w)) {
                    w.comps[i].t = 0.0;
                }
            }
            18 | 19 => get_state(&mut g, &mut w, &tgt),
            20 => set_state(&mut g, &mut w, &tgt),
            21 => free_state(&mut g, &mut w, &tgt),
            22 | 23 => serialize(&mut g, &mut w, &tgt),
            24 | 25 => deserialize(&mut g, &mut w, &tgt),
            26 | 27 => status_query(&mut g, &mut w, &tgt),
            28 => debug_logging(&mut g, &mut w, &tgt),
            29 => {
                if g.one_in(4) {
                    unsupported(&mut g, &mut w, &tgt)
                } else {
                    derivatives(&mut g, &mut w, &tgt)
                }
            }
            30 => versions(),
            _ if g.one_in(8) => {
                // Instance-less calls on NULL: all must be refused, none may crash.
                st("fmi2DoStep", fmi!("fmi2DoStep", ffi::fmi2DoStep(null_mut(), 0.0, 1e-3, 0)));
                st("fmi2Reset", fmi!("fmi2Reset", ffi::fmi2Reset(null_mut())));
            }
            _ => model_exchange(&mut g, &mut w, &tgt),
        }
    }
    cleanup(&mut w);
});
