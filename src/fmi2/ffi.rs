//! The FMI 2.0 C ABI: the 34 common and co-simulation functions and the 10 of model
//! exchange. The only module with
//! `unsafe`. Every function body runs inside `guard` or `with_instance`: pointers are
//! checked, panics are caught and turned into fmi2Error, and the instance's state-mask checks
//! and logging live in `instance.rs`.

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::instance::{allowed, EventInfo, Instance, Phase};
use super::{Interface, Status};
use crate::ExportedModel as M;

pub type Component = *mut c_void;
pub type ComponentEnvironment = *mut c_void;
pub type FmuState = *mut c_void;
pub type ValueReference = c_uint;
pub type Boolean = c_int;
pub type FmiString = *const c_char;

pub type Logger =
    unsafe extern "C" fn(ComponentEnvironment, FmiString, c_int, FmiString, FmiString, ...);

/// fmi2CallbackFunctions.
#[repr(C)]
pub struct CallbackFunctions {
    pub logger: Option<Logger>,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(ComponentEnvironment, c_int)>,
    pub component_environment: ComponentEnvironment,
}

const COMPONENT_MAGIC: u64 = 0x5345_5256_4f43_594c;
const STATE_MAGIC: u64 = 0x5345_5256_4f53_5441;
const FMI2_MODEL_EXCHANGE: c_int = 0;
const FMI2_COSIMULATION: c_int = 1;
const FMI2_DO_STEP_STATUS: c_int = 0;
const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;
const FMI2_TERMINATED: c_int = 3;

/// What a component pointer points to.
struct ComponentBox {
    magic: u64,
    inst: Instance<M>,
}

/// What an FMUstate pointer points to: a checked, serialized snapshot.
struct StateBox {
    magic: u64,
    blob: Vec<u8>,
}

/// The master's logger and environment, carried into a `Send` closure.
struct RawLogger {
    logger: Logger,
    env: ComponentEnvironment,
    name: CString,
}
// SAFETY: the FMI standard lets an instance be used from any thread (one at a time); the
// environment pointer is the master's and is only passed back to its own logger.
unsafe impl Send for RawLogger {}

fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

impl RawLogger {
    fn call(&self, status: Status, category: &str, message: &str) {
        let (cat, msg) = (c_string(category), c_string(message));
        // SAFETY: the logger comes from the master's callback struct; "%s" keeps any '%' in
        // the message from being read as a format directive.
        unsafe {
            (self.logger)(
                self.env,
                self.name.as_ptr(),
                status as c_int,
                cat.as_ptr(),
                c"%s".as_ptr(),
                msg.as_ptr(),
            )
        }
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `f`, turning a panic into `on_panic`.
fn guard<T>(on_panic: T, f: impl FnOnce() -> T) -> T {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(on_panic)
}

/// Resolves the component pointer and runs `f` on the instance; a NULL or foreign pointer is
/// refused, and a panic puts the instance into the Error state with a log line.
///
/// # Safety
/// `c` is NULL or a pointer fmi2Instantiate returned and fmi2FreeInstance has not freed.
unsafe fn with_instance(c: Component, f: impl FnOnce(&mut Instance<M>) -> Status) -> c_int {
    if c.is_null() {
        return Status::Error as c_int;
    }
    let cb = c as *mut ComponentBox;
    // SAFETY: non-null; the magic check refuses pointers that are not ours (best effort).
    let boxed = unsafe { &mut *cb };
    if boxed.magic != COMPONENT_MAGIC {
        return Status::Error as c_int;
    }
    match catch_unwind(AssertUnwindSafe(|| f(&mut boxed.inst))) {
        Ok(s) => s as c_int,
        Err(p) => {
            boxed.inst.phase = Phase::Error;
            boxed.inst.error(&format!(
                "internal error (caught panic): {}; call fmi2Reset or fmi2FreeInstance",
                panic_text(&*p)
            ));
            Status::Error as c_int
        }
    }
}

/// A C array as a slice; NULL is accepted only for an empty array.
fn slice<'a, T>(ptr: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: the master passes n valid elements (FMI 2.0 calling convention).
        Some(unsafe { std::slice::from_raw_parts(ptr, n) })
    }
}

fn slice_mut<'a, T>(ptr: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: as in `slice`, for the output array.
        Some(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
    }
}

fn null_arg(inst: &Instance<M>, function: &str, what: &str) -> Status {
    inst.error(&format!("{function}: {what} is NULL"))
}

/// The `non_null!` guard: binds a slice or returns fmi2Error with a log line.
macro_rules! non_null {
    ($inst:expr, $f:expr, $name:literal, count $kind:ident($p:expr, $n:expr), $count:literal) => {
        match $kind($p, $n) {
            Some(s) => s,
            None => return null_arg($inst, $f, concat!($name, " with ", $count, " > 0")),
        }
    };
    ($inst:expr, $f:literal, $name:literal, slice($p:expr, $n:expr)) => {
        match slice($p, $n) {
            Some(s) => s,
            None => return null_arg($inst, $f, concat!($name, " with nvr > 0")),
        }
    };
    ($inst:expr, $f:literal, $name:literal, slice_mut($p:expr, $n:expr)) => {
        match slice_mut($p, $n) {
            Some(s) => s,
            None => return null_arg($inst, $f, concat!($name, " with nvr > 0")),
        }
    };
}

fn opt_str<'a>(p: FmiString) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        // SAFETY: non-null C strings from the master are NUL-terminated.
        unsafe { CStr::from_ptr(p) }.to_str().ok()
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> FmiString {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> FmiString {
    c"2.0".as_ptr()
}

/// # Safety
/// C ABI: pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: FmiString,
    fmu_type: c_int,
    guid: FmiString,
    resource_location: FmiString,
    functions: *const CallbackFunctions,
    _visible: Boolean,
    logging_on: Boolean,
) -> Component {
    guard(std::ptr::null_mut(), || {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-null callback struct from the master.
        let cbs = unsafe { &*functions };
        let name = opt_str(instance_name);
        let raw = cbs.logger.map(|logger| RawLogger {
            logger,
            env: cbs.component_environment,
            name: c_string(name.unwrap_or("")),
        });
        let say = |raw: &Option<RawLogger>, msg: &str| {
            if let Some(r) = raw {
                r.call(Status::Error, "logStatusError", msg);
            }
        };
        let Some(_) = name else {
            say(&raw, "fmi2Instantiate: instanceName is NULL or not UTF-8");
            return std::ptr::null_mut();
        };
        let interface = match fmu_type {
            FMI2_MODEL_EXCHANGE => Interface::ModelExchange,
            FMI2_COSIMULATION => Interface::CoSimulation,
            _ => {
                say(&raw, &format!("fmi2Instantiate: fmuType {fmu_type} is neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)"));
                return std::ptr::null_mut();
            }
        };
        let Some(guid) = opt_str(guid) else {
            say(&raw, "fmi2Instantiate: fmuGUID is NULL");
            return std::ptr::null_mut();
        };
        let sink = raw.map(|r| Box::new(move |s: Status, c: &str, m: &str| r.call(s, c, m)) as _);
        match Instance::<M>::new(
            interface,
            guid,
            opt_str(resource_location),
            sink,
            logging_on != 0,
        ) {
            Ok(inst) => Box::into_raw(Box::new(ComponentBox {
                magic: COMPONENT_MAGIC,
                inst,
            })) as Component,
            Err((sink, msg)) => {
                if let Some(s) = sink {
                    s(Status::Error, "logStatusError", &msg);
                }
                std::ptr::null_mut()
            }
        }
    })
}

/// # Safety
/// `c` is NULL or a component from fmi2Instantiate not yet freed.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
    guard((), || {
        if c.is_null() {
            return;
        }
        let cb = c as *mut ComponentBox;
        // SAFETY: non-null; refused unless it carries our magic.
        if unsafe { (*cb).magic } != COMPONENT_MAGIC {
            return;
        }
        // SAFETY: created by Box::into_raw in fmi2Instantiate; the magic is cleared first.
        unsafe {
            (*cb).magic = 0;
            drop(Box::from_raw(cb));
        }
    })
}

/// # Safety
/// C ABI: `categories` holds `n` C strings.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Component,
    on: Boolean,
    n: usize,
    categories: *const FmiString,
) -> c_int {
    with_instance(c, |inst| {
        let cats = non_null!(
            inst,
            "fmi2SetDebugLogging",
            "categories",
            slice(categories, n)
        );
        let mut names = Vec::with_capacity(cats.len());
        for &p in cats {
            match opt_str(p) {
                Some(s) => names.push(s.to_string()),
                None => return null_arg(inst, "fmi2SetDebugLogging", "a category name"),
            }
        }
        inst.set_debug_logging(on != 0, &names)
    })
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Component,
    tolerance_defined: Boolean,
    tolerance: f64,
    start_time: f64,
    stop_time_defined: Boolean,
    stop_time: f64,
) -> c_int {
    with_instance(c, |inst| {
        inst.setup_experiment(
            (tolerance_defined != 0).then_some(tolerance),
            start_time,
            (stop_time_defined != 0).then_some(stop_time),
        )
    })
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Component) -> c_int {
    with_instance(c, |inst| inst.enter_initialization_mode())
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Component) -> c_int {
    with_instance(c, |inst| inst.exit_initialization_mode())
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: Component) -> c_int {
    with_instance(c, |inst| inst.terminate())
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: Component) -> c_int {
    with_instance(c, |inst| inst.reset())
}

/// # Safety
/// C ABI: `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: Component,
    vr: *const ValueReference,
    nvr: usize,
    value: *mut f64,
) -> c_int {
    with_instance(c, |inst| {
        let vrs = non_null!(inst, "fmi2GetReal", "vr", slice(vr, nvr));
        let out = non_null!(inst, "fmi2GetReal", "value", slice_mut(value, nvr));
        inst.get_real(vrs, out)
    })
}

/// # Safety
/// C ABI: `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: Component,
    vr: *const ValueReference,
    nvr: usize,
    value: *const f64,
) -> c_int {
    with_instance(c, |inst| {
        let vrs = non_null!(inst, "fmi2SetReal", "vr", slice(vr, nvr));
        let vals = non_null!(inst, "fmi2SetReal", "value", slice(value, nvr));
        inst.set_real(vrs, vals)
    })
}

/// # Safety
/// C ABI: `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: Component,
    vr: *const ValueReference,
    nvr: usize,
    value: *mut c_int,
) -> c_int {
    with_instance(c, |inst| {
        let vrs = non_null!(inst, "fmi2GetInteger", "vr", slice(vr, nvr));
        let out = non_null!(inst, "fmi2GetInteger", "value", slice_mut(value, nvr));
        inst.get_integer(vrs, out)
    })
}

/// # Safety
/// C ABI: `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: Component,
    vr: *const ValueReference,
    nvr: usize,
    value: *const c_int,
) -> c_int {
    with_instance(c, |inst| {
        let vrs = non_null!(inst, "fmi2SetInteger", "vr", slice(vr, nvr));
        let vals = non_null!(inst, "fmi2SetInteger", "value", slice(value, nvr));
        inst.set_integer(vrs, vals)
    })
}

macro_rules! no_variables_of_kind {
    ($fn:ident, $name:literal, $kind:literal, $mask:expr, $val:ty) => {
        /// # Safety
        /// C ABI: `vr` and `value` hold `nvr` elements.
        #[no_mangle]
        pub unsafe extern "C" fn $fn(
            c: Component,
            vr: *const ValueReference,
            nvr: usize,
            value: $val,
        ) -> c_int {
            with_instance(c, |inst| {
                let vrs = non_null!(inst, $name, "vr", slice(vr, nvr));
                if nvr > 0 && value.is_null() {
                    return null_arg(inst, $name, "value with nvr > 0");
                }
                inst.no_such_variables($name, $kind, vrs, $mask)
            })
        }
    };
}

no_variables_of_kind!(
    fmi2GetBoolean,
    "fmi2GetBoolean",
    "Boolean",
    allowed::GET,
    *mut Boolean
);
no_variables_of_kind!(
    fmi2GetString,
    "fmi2GetString",
    "String",
    allowed::GET,
    *mut FmiString
);
no_variables_of_kind!(
    fmi2SetBoolean,
    "fmi2SetBoolean",
    "Boolean",
    allowed::SET_DISCRETE,
    *const Boolean
);
no_variables_of_kind!(
    fmi2SetString,
    "fmi2SetString",
    "String",
    allowed::SET_DISCRETE,
    *const FmiString
);

/// Resolves an FMUstate pointer made by this library.
fn state_box<'a>(s: FmuState) -> Option<&'a mut StateBox> {
    if s.is_null() {
        return None;
    }
    // SAFETY: non-null; refused unless it carries our magic.
    let b = unsafe { &mut *(s as *mut StateBox) };
    (b.magic == STATE_MAGIC).then_some(b)
}

/// # Safety
/// C ABI: `state` points to an FMUstate (NULL or one from this FMU).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Component, state: *mut FmuState) -> c_int {
    with_instance(c, |inst| {
        if let Err(s) = inst.check_phase("fmi2GetFMUstate", allowed::STATE) {
            return s;
        }
        if state.is_null() {
            return null_arg(inst, "fmi2GetFMUstate", "FMUstate");
        }
        let blob = inst.save_state();
        // SAFETY: non-null out pointer from the master.
        let current = unsafe { *state };
        if current.is_null() {
            let b = Box::new(StateBox {
                magic: STATE_MAGIC,
                blob,
            });
            // SAFETY: as above.
            unsafe { *state = Box::into_raw(b) as FmuState };
        } else {
            match state_box(current) {
                Some(b) => b.blob = blob,
                None => {
                    return inst.error(
                        "fmi2GetFMUstate: *FMUstate is neither NULL nor a state of this FMU",
                    )
                }
            }
        }
        Status::Ok
    })
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Component, state: FmuState) -> c_int {
    with_instance(c, |inst| {
        if let Err(s) = inst.check_phase("fmi2SetFMUstate", allowed::STATE) {
            return s;
        }
        let Some(b) = state_box(state) else {
            return inst.error("fmi2SetFMUstate: FMUstate is NULL or not a state of this FMU");
        };
        match inst.restore_state(&b.blob) {
            Ok(()) => Status::Ok,
            Err(e) => inst.error(&format!("fmi2SetFMUstate: refused: {e}")),
        }
    })
}

/// # Safety
/// C ABI: `state` points to an FMUstate (NULL or one from this FMU).
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Component, state: *mut FmuState) -> c_int {
    with_instance(c, |inst| {
        if state.is_null() {
            return Status::Ok;
        }
        // SAFETY: non-null pointer to the master's FMUstate variable.
        let current = unsafe { *state };
        if current.is_null() {
            return Status::Ok;
        }
        let Some(b) = state_box(current) else {
            return inst.error("fmi2FreeFMUstate: *FMUstate is not a state of this FMU");
        };
        b.magic = 0;
        // SAFETY: made by Box::into_raw in fmi2GetFMUstate or fmi2DeSerializeFMUstate.
        unsafe {
            drop(Box::from_raw(current as *mut StateBox));
            *state = std::ptr::null_mut();
        }
        Status::Ok
    })
}

/// # Safety
/// C ABI: `size` is a valid out pointer.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: Component,
    state: FmuState,
    size: *mut usize,
) -> c_int {
    with_instance(c, |inst| {
        let Some(b) = state_box(state) else {
            return inst
                .error("fmi2SerializedFMUstateSize: FMUstate is NULL or not a state of this FMU");
        };
        if size.is_null() {
            return null_arg(inst, "fmi2SerializedFMUstateSize", "size");
        }
        // SAFETY: non-null out pointer.
        unsafe { *size = b.blob.len() };
        Status::Ok
    })
}

/// # Safety
/// C ABI: `bytes` holds `size` bytes.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: Component,
    state: FmuState,
    bytes: *mut c_char,
    size: usize,
) -> c_int {
    with_instance(c, |inst| {
        let Some(b) = state_box(state) else {
            return inst
                .error("fmi2SerializeFMUstate: FMUstate is NULL or not a state of this FMU");
        };
        if size < b.blob.len() {
            return inst.error(&format!(
                "fmi2SerializeFMUstate: buffer of {size} bytes is smaller than the {} the state needs (fmi2SerializedFMUstateSize)",
                b.blob.len()
            ));
        }
        let out = non_null!(
            inst,
            "fmi2SerializeFMUstate",
            "serializedState",
            slice_mut(bytes as *mut u8, size)
        );
        out[..b.blob.len()].copy_from_slice(&b.blob);
        Status::Ok
    })
}

/// # Safety
/// C ABI: `bytes` holds `size` bytes; `state` is a valid out pointer.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: Component,
    bytes: *const c_char,
    size: usize,
    state: *mut FmuState,
) -> c_int {
    with_instance(c, |inst| {
        if state.is_null() {
            return null_arg(inst, "fmi2DeSerializeFMUstate", "FMUstate");
        }
        let blob = non_null!(
            inst,
            "fmi2DeSerializeFMUstate",
            "serializedState",
            slice(bytes as *const u8, size)
        );
        if let Err(e) = Instance::<M>::decode_state(blob) {
            return inst.error(&format!("fmi2DeSerializeFMUstate: refused: {e}"));
        }
        let b = Box::new(StateBox {
            magic: STATE_MAGIC,
            blob: blob.to_vec(),
        });
        // SAFETY: non-null out pointer; a state already there is the master's to free.
        unsafe { *state = Box::into_raw(b) as FmuState };
        Status::Ok
    })
}

/// # Safety
/// C ABI: `unknown` and `dv_unknown` hold `nu` elements, `known` and `dv_known` `nk`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: Component,
    unknown: *const ValueReference,
    nu: usize,
    known: *const ValueReference,
    nk: usize,
    dv_known: *const f64,
    dv_unknown: *mut f64,
) -> c_int {
    with_instance(c, |inst| {
        let f = "fmi2GetDirectionalDerivative";
        let unknowns = non_null!(inst, f, "vUnknown_ref", count slice(unknown, nu), "nUnknown");
        let knowns = non_null!(inst, f, "vKnown_ref", count slice(known, nk), "nKnown");
        let seed = non_null!(inst, f, "dvKnown", count slice(dv_known, nk), "nKnown");
        let out = non_null!(inst, f, "dvUnknown", count slice_mut(dv_unknown, nu), "nUnknown");
        inst.get_directional_derivative(unknowns, knowns, seed, out)
    })
}

/// # Safety
/// C ABI: `vr`, `order` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: Component,
    vr: *const ValueReference,
    nvr: usize,
    order: *const c_int,
    value: *const f64,
) -> c_int {
    with_instance(c, |inst| {
        let vrs = non_null!(inst, "fmi2SetRealInputDerivatives", "vr", slice(vr, nvr));
        let orders = non_null!(
            inst,
            "fmi2SetRealInputDerivatives",
            "order",
            slice(order, nvr)
        );
        let vals = non_null!(
            inst,
            "fmi2SetRealInputDerivatives",
            "value",
            slice(value, nvr)
        );
        inst.set_input_derivatives(vrs, orders, vals)
    })
}

/// # Safety
/// C ABI: `vr`, `order` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: Component,
    vr: *const ValueReference,
    nvr: usize,
    order: *const c_int,
    value: *mut f64,
) -> c_int {
    with_instance(c, |inst| {
        let vrs = non_null!(inst, "fmi2GetRealOutputDerivatives", "vr", slice(vr, nvr));
        let orders = non_null!(
            inst,
            "fmi2GetRealOutputDerivatives",
            "order",
            slice(order, nvr)
        );
        let out = non_null!(
            inst,
            "fmi2GetRealOutputDerivatives",
            "value",
            slice_mut(value, nvr)
        );
        inst.get_output_derivatives(vrs, orders, out)
    })
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(c: Component, t: f64, h: f64, _no_set_prior: Boolean) -> c_int {
    with_instance(c, |inst| inst.do_step(t, h))
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: Component) -> c_int {
    with_instance(c, |inst| {
        inst.error("fmi2CancelStep: no asynchronous step is running (fmi2DoStep never returns fmi2Pending)")
    })
}

/// Reads a status kind into `value`, or explains why not.
fn status_query<T>(inst: &Instance<M>, function: &str, value: *mut T, answer: Option<T>) -> Status {
    if let Err(s) = inst.check_cs(function, allowed::STATUS) {
        return s;
    }
    if value.is_null() {
        return null_arg(inst, function, "value");
    }
    match answer {
        Some(v) => {
            // SAFETY: non-null out pointer.
            unsafe { *value = v };
            Status::Ok
        }
        None => {
            inst.log(
                Status::Discard,
                "logStatusDiscard",
                &format!("{function}: this status kind is not provided"),
            );
            Status::Discard
        }
    }
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: Component, kind: c_int, value: *mut c_int) -> c_int {
    with_instance(c, |inst| {
        let answer = (kind == FMI2_DO_STEP_STATUS).then(|| if inst.terminated() { Status::Discard } else { Status::Ok } as c_int);
        status_query(inst, "fmi2GetStatus", value, answer)
    })
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: Component, kind: c_int, value: *mut f64) -> c_int {
    with_instance(c, |inst| {
        let answer = (kind == FMI2_LAST_SUCCESSFUL_TIME).then(|| inst.last_successful_time());
        status_query(inst, "fmi2GetRealStatus", value, answer)
    })
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: Component,
    _kind: c_int,
    value: *mut c_int,
) -> c_int {
    with_instance(c, |inst| {
        status_query(inst, "fmi2GetIntegerStatus", value, None)
    })
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: Component,
    kind: c_int,
    value: *mut Boolean,
) -> c_int {
    with_instance(c, |inst| {
        let answer = (kind == FMI2_TERMINATED).then(|| inst.terminated() as Boolean);
        status_query(inst, "fmi2GetBooleanStatus", value, answer)
    })
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: Component,
    _kind: c_int,
    value: *mut FmiString,
) -> c_int {
    with_instance(c, |inst| {
        status_query(inst, "fmi2GetStringStatus", value, None)
    })
}

// Model exchange (FMI 2.0 §3.2): the master integrates; see instance/model_exchange.rs.

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterEventMode(c: Component) -> c_int {
    with_instance(c, |inst| inst.enter_event_mode())
}

/// fmi2EventInfo as C lays it out.
#[repr(C)]
pub struct CEventInfo {
    pub new_discrete_states_needed: Boolean,
    pub terminate_simulation: Boolean,
    pub nominals_of_continuous_states_changed: Boolean,
    pub values_of_continuous_states_changed: Boolean,
    pub next_event_time_defined: Boolean,
    pub next_event_time: f64,
}

impl From<EventInfo> for CEventInfo {
    fn from(e: EventInfo) -> Self {
        CEventInfo {
            new_discrete_states_needed: e.new_discrete_states_needed as Boolean,
            terminate_simulation: e.terminate_simulation as Boolean,
            nominals_of_continuous_states_changed: e.nominals_of_continuous_states_changed
                as Boolean,
            values_of_continuous_states_changed: e.values_of_continuous_states_changed as Boolean,
            next_event_time_defined: e.next_event_time_defined as Boolean,
            next_event_time: e.next_event_time,
        }
    }
}

/// # Safety
/// C ABI: `info` points to an fmi2EventInfo.
#[no_mangle]
pub unsafe extern "C" fn fmi2NewDiscreteStates(c: Component, info: *mut CEventInfo) -> c_int {
    with_instance(c, |inst| {
        if info.is_null() {
            return null_arg(inst, "fmi2NewDiscreteStates", "fmi2EventInfo");
        }
        match inst.new_discrete_states() {
            Ok(e) => {
                // SAFETY: non-null out pointer to the master's struct.
                unsafe { *info = e.into() };
                Status::Ok
            }
            Err(s) => s,
        }
    })
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: Component) -> c_int {
    with_instance(c, |inst| inst.enter_continuous_time_mode())
}

/// # Safety
/// C ABI: `enter_event_mode` and `terminate` point to fmi2Booleans.
#[no_mangle]
pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
    c: Component,
    _no_set_prior: Boolean,
    enter_event_mode: *mut Boolean,
    terminate: *mut Boolean,
) -> c_int {
    with_instance(c, |inst| {
        let f = "fmi2CompletedIntegratorStep";
        if enter_event_mode.is_null() {
            return null_arg(inst, f, "enterEventMode");
        }
        if terminate.is_null() {
            return null_arg(inst, f, "terminateSimulation");
        }
        match inst.completed_integrator_step() {
            Ok((event, stop)) => {
                // SAFETY: both out pointers checked non-null above.
                unsafe {
                    *enter_event_mode = event as Boolean;
                    *terminate = stop as Boolean;
                }
                Status::Ok
            }
            Err(s) => s,
        }
    })
}

/// # Safety
/// C ABI: `c` is NULL or a live instance of this FMU; pointers as in FMI 2.0 §2.1.5.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetTime(c: Component, time: f64) -> c_int {
    with_instance(c, |inst| inst.set_time(time))
}

/// # Safety
/// C ABI: `x` holds `nx` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetContinuousStates(c: Component, x: *const f64, nx: usize) -> c_int {
    with_instance(c, |inst| {
        let f = "fmi2SetContinuousStates";
        let x = non_null!(inst, f, "x", count slice(x, nx), "nx");
        inst.set_continuous_states(x)
    })
}

/// # Safety
/// C ABI: `dx` holds `nx` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDerivatives(c: Component, dx: *mut f64, nx: usize) -> c_int {
    with_instance(c, |inst| {
        let f = "fmi2GetDerivatives";
        let dx = non_null!(inst, f, "derivatives", count slice_mut(dx, nx), "nx");
        inst.get_derivatives(dx)
    })
}

/// # Safety
/// C ABI: `z` holds `ni` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetEventIndicators(c: Component, z: *mut f64, ni: usize) -> c_int {
    with_instance(c, |inst| {
        let f = "fmi2GetEventIndicators";
        let z = non_null!(inst, f, "eventIndicators", count slice_mut(z, ni), "ni");
        inst.get_event_indicators(z)
    })
}

/// # Safety
/// C ABI: `x` holds `nx` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetContinuousStates(c: Component, x: *mut f64, nx: usize) -> c_int {
    with_instance(c, |inst| {
        let f = "fmi2GetContinuousStates";
        let x = non_null!(inst, f, "x", count slice_mut(x, nx), "nx");
        inst.get_continuous_states(x)
    })
}

/// # Safety
/// C ABI: `x_nominal` holds `nx` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
    c: Component,
    x_nominal: *mut f64,
    nx: usize,
) -> c_int {
    with_instance(c, |inst| {
        let f = "fmi2GetNominalsOfContinuousStates";
        let n = non_null!(inst, f, "x_nominal", count slice_mut(x_nominal, nx), "nx");
        inst.get_nominals(n)
    })
}
