//! The crate's exported C signatures checked against the FMI 2.0 standard's headers at compile
//! time.
//!
//! `fmi-sys` runs bindgen over the standard's `fmi2Functions.h` (FMI 2.0.4) and so holds every
//! function type of `fmi2FunctionTypes.h` as a Rust function-pointer type (`fmi2DoStepTYPE`,
//! ...). For each of them the crate's function `servo_cylinder::fmi2::ffi::fmi2*` must have the
//! same C signature, or this library does not build. "The same" is [`SameAbi`]: the identical
//! type, with two rules where the crate's Rust types are not bindgen's:
//! - the C structs (`fmi2CallbackFunctions`, `fmi2EventInfo`) are the crate's own `#[repr(C)]`
//!   structs, equal field by field and in size, alignment and offsets;
//! - a C enum (`fmi2Status`, `fmi2Type`, `fmi2StatusKind`) is the crate's `c_int` where bindgen
//!   writes `c_uint`. GCC and Clang give an enum without negative values the type `unsigned int`,
//!   bindgen copies that; both are 32-bit integers passed and returned alike in the C ABI, and
//!   the enum's constants (0 ... 5) are `int` in C. This rule admits `c_int` for any `c_uint`
//!   of the header, so it would also pass a value reference declared `c_int` (the crate uses
//!   its `ValueReference = c_uint` there, checked exactly below).
//!
//! The tests below check that the list is the header's list of functions and that the
//! packaged FMU's shared library exports every one of them.

use std::ffi::{c_char, c_int, c_uint, c_void};

use fmi_sys::fmi2 as h;
use servo_cylinder::fmi2::ffi;

/// `Self` passes through the C ABI as the header's type `H`.
pub trait SameAbi<H> {}

macro_rules! identical {
    ($($t:ty),*) => { $(impl SameAbi<$t> for $t {})* };
}
identical!(f64, usize, c_int, c_uint, c_char, c_void, ());

/// A C enum: the crate's `c_int` for bindgen's `c_uint` (see the module documentation).
impl SameAbi<c_uint> for c_int {}

impl<C: SameAbi<H>, H> SameAbi<*const H> for *const C {}
impl<C: SameAbi<H>, H> SameAbi<*mut H> for *mut C {}
impl<C: SameAbi<H>, H> SameAbi<Option<H>> for Option<C> {}

macro_rules! functions {
    ($(($($c:ident $h:ident),*)),*) => {$(
        impl<RC: SameAbi<RH>, RH, $($c: SameAbi<$h>, $h),*>
            SameAbi<unsafe extern "C" fn($($h),*) -> RH> for unsafe extern "C" fn($($c),*) -> RC {}
    )*};
}
functions!(
    (),
    (C1 H1),
    (C1 H1, C2 H2),
    (C1 H1, C2 H2, C3 H3),
    (C1 H1, C2 H2, C3 H3, C4 H4),
    (C1 H1, C2 H2, C3 H3, C4 H4, C5 H5),
    (C1 H1, C2 H2, C3 H3, C4 H4, C5 H5, C6 H6),
    (C1 H1, C2 H2, C3 H3, C4 H4, C5 H5, C6 H6, C7 H7)
);

/// fmi2CallbackLogger: five arguments and C varargs.
impl<C1, C2, C3, C4, C5, H1, H2, H3, H4, H5> SameAbi<unsafe extern "C" fn(H1, H2, H3, H4, H5, ...)>
    for unsafe extern "C" fn(C1, C2, C3, C4, C5, ...)
where
    C1: SameAbi<H1>,
    C2: SameAbi<H2>,
    C3: SameAbi<H3>,
    C4: SameAbi<H4>,
    C5: SameAbi<H5>,
{
}

impl SameAbi<h::fmi2CallbackFunctions> for ffi::CallbackFunctions {}
impl SameAbi<h::fmi2EventInfo> for ffi::CEventInfo {}

/// Type-checks `C: SameAbi<H>`; never called.
fn same<C: SameAbi<H>, H>(_: &C, _: &H) {}

/// The structs field by field: types here, layout in the constant below.
#[allow(dead_code)]
fn struct_fields(c: &ffi::CallbackFunctions, e: &ffi::CEventInfo) {
    let hc: &h::fmi2CallbackFunctions = unreachable_ref();
    same(&c.logger, &hc.logger);
    same(&c.allocate_memory, &hc.allocateMemory);
    same(&c.free_memory, &hc.freeMemory);
    same(&c.step_finished, &hc.stepFinished);
    same(&c.component_environment, &hc.componentEnvironment);
    let he: &h::fmi2EventInfo = unreachable_ref();
    same(&e.new_discrete_states_needed, &he.newDiscreteStatesNeeded);
    same(&e.terminate_simulation, &he.terminateSimulation);
    same(
        &e.nominals_of_continuous_states_changed,
        &he.nominalsOfContinuousStatesChanged,
    );
    same(
        &e.values_of_continuous_states_changed,
        &he.valuesOfContinuousStatesChanged,
    );
    same(&e.next_event_time_defined, &he.nextEventTimeDefined);
    same(&e.next_event_time, &he.nextEventTime);
}

fn unreachable_ref<T>() -> &'static T {
    unreachable!("a type-level check only")
}

macro_rules! layout {
    ($c:ty, $h:ty, $($cf:ident $hf:ident),*) => {
        assert!(std::mem::size_of::<$c>() == std::mem::size_of::<$h>());
        assert!(std::mem::align_of::<$c>() == std::mem::align_of::<$h>());
        $(assert!(std::mem::offset_of!($c, $cf) == std::mem::offset_of!($h, $hf));)*
    };
}

const _: () = {
    layout!(
        ffi::CallbackFunctions,
        h::fmi2CallbackFunctions,
        logger logger,
        allocate_memory allocateMemory,
        free_memory freeMemory,
        step_finished stepFinished,
        component_environment componentEnvironment
    );
    layout!(
        ffi::CEventInfo,
        h::fmi2EventInfo,
        new_discrete_states_needed newDiscreteStatesNeeded,
        terminate_simulation terminateSimulation,
        nominals_of_continuous_states_changed nominalsOfContinuousStatesChanged,
        values_of_continuous_states_changed valuesOfContinuousStatesChanged,
        next_event_time_defined nextEventTimeDefined,
        next_event_time nextEventTime
    );
};

/// The crate's own aliases where the header's type is exact.
#[allow(dead_code)]
fn aliases(
    vr: ffi::ValueReference,
    b: ffi::Boolean,
    s: ffi::FmiString,
    c: ffi::Component,
    e: ffi::ComponentEnvironment,
    st: ffi::FmuState,
) -> (
    h::fmi2ValueReference,
    h::fmi2Boolean,
    h::fmi2String,
    h::fmi2Component,
    h::fmi2ComponentEnvironment,
    h::fmi2FMUstate,
) {
    (vr, b, s, c, e, st)
}

macro_rules! signatures {
    ($($name:ident: $ty:ident ($($arg:tt)*);)*) => {
        /// Every function type of the standard's fmi2FunctionTypes.h, by its function's name.
        pub const FUNCTIONS: &[&str] = &[$(stringify!($name)),*];

        /// The crate's function against the header's type, for each; never called.
        #[allow(dead_code)]
        fn signatures() {
            $(
                let header: h::$ty = None;
                same(&Some(ffi::$name as unsafe extern "C" fn($($arg)*) -> _), &header);
            )*
        }

        /// Whether the loaded library resolved each function of [`FUNCTIONS`], in that order.
        pub fn resolved(b: &h::Fmi2Binding) -> Vec<(&'static str, bool)> {
            vec![$((stringify!($name), b.$name.is_ok())),*]
        }
    };
}

signatures! {
    // common to model exchange and co-simulation
    fmi2GetTypesPlatform: fmi2GetTypesPlatformTYPE ();
    fmi2GetVersion: fmi2GetVersionTYPE ();
    fmi2SetDebugLogging: fmi2SetDebugLoggingTYPE (_, _, _, _);
    fmi2Instantiate: fmi2InstantiateTYPE (_, _, _, _, _, _, _);
    fmi2FreeInstance: fmi2FreeInstanceTYPE (_);
    fmi2SetupExperiment: fmi2SetupExperimentTYPE (_, _, _, _, _, _);
    fmi2EnterInitializationMode: fmi2EnterInitializationModeTYPE (_);
    fmi2ExitInitializationMode: fmi2ExitInitializationModeTYPE (_);
    fmi2Terminate: fmi2TerminateTYPE (_);
    fmi2Reset: fmi2ResetTYPE (_);
    fmi2GetReal: fmi2GetRealTYPE (_, _, _, _);
    fmi2GetInteger: fmi2GetIntegerTYPE (_, _, _, _);
    fmi2GetBoolean: fmi2GetBooleanTYPE (_, _, _, _);
    fmi2GetString: fmi2GetStringTYPE (_, _, _, _);
    fmi2SetReal: fmi2SetRealTYPE (_, _, _, _);
    fmi2SetInteger: fmi2SetIntegerTYPE (_, _, _, _);
    fmi2SetBoolean: fmi2SetBooleanTYPE (_, _, _, _);
    fmi2SetString: fmi2SetStringTYPE (_, _, _, _);
    fmi2GetFMUstate: fmi2GetFMUstateTYPE (_, _);
    fmi2SetFMUstate: fmi2SetFMUstateTYPE (_, _);
    fmi2FreeFMUstate: fmi2FreeFMUstateTYPE (_, _);
    fmi2SerializedFMUstateSize: fmi2SerializedFMUstateSizeTYPE (_, _, _);
    fmi2SerializeFMUstate: fmi2SerializeFMUstateTYPE (_, _, _, _);
    fmi2DeSerializeFMUstate: fmi2DeSerializeFMUstateTYPE (_, _, _, _);
    fmi2GetDirectionalDerivative: fmi2GetDirectionalDerivativeTYPE (_, _, _, _, _, _, _);
    // model exchange
    fmi2EnterEventMode: fmi2EnterEventModeTYPE (_);
    fmi2NewDiscreteStates: fmi2NewDiscreteStatesTYPE (_, _);
    fmi2EnterContinuousTimeMode: fmi2EnterContinuousTimeModeTYPE (_);
    fmi2CompletedIntegratorStep: fmi2CompletedIntegratorStepTYPE (_, _, _, _);
    fmi2SetTime: fmi2SetTimeTYPE (_, _);
    fmi2SetContinuousStates: fmi2SetContinuousStatesTYPE (_, _, _);
    fmi2GetDerivatives: fmi2GetDerivativesTYPE (_, _, _);
    fmi2GetEventIndicators: fmi2GetEventIndicatorsTYPE (_, _, _);
    fmi2GetContinuousStates: fmi2GetContinuousStatesTYPE (_, _, _);
    fmi2GetNominalsOfContinuousStates: fmi2GetNominalsOfContinuousStatesTYPE (_, _, _);
    // co-simulation
    fmi2SetRealInputDerivatives: fmi2SetRealInputDerivativesTYPE (_, _, _, _, _);
    fmi2GetRealOutputDerivatives: fmi2GetRealOutputDerivativesTYPE (_, _, _, _, _);
    fmi2DoStep: fmi2DoStepTYPE (_, _, _, _);
    fmi2CancelStep: fmi2CancelStepTYPE (_);
    fmi2GetStatus: fmi2GetStatusTYPE (_, _, _);
    fmi2GetRealStatus: fmi2GetRealStatusTYPE (_, _, _);
    fmi2GetIntegerStatus: fmi2GetIntegerStatusTYPE (_, _, _);
    fmi2GetBooleanStatus: fmi2GetBooleanStatusTYPE (_, _, _);
    fmi2GetStringStatus: fmi2GetStringStatusTYPE (_, _, _);
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;
    use std::path::PathBuf;

    /// The directory of the FMI 2.0 headers fmi-sys generated its bindings from, found through
    /// `cargo metadata` (the package's manifest in the local registry).
    fn header_dir() -> PathBuf {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let out = std::process::Command::new(cargo)
            .args([
                "metadata",
                "--format-version",
                "1",
                "--offline",
                "--manifest-path",
            ])
            .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
            .output()
            .expect("cargo metadata runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let pkg = meta["packages"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == "fmi-sys")
            .expect("fmi-sys in the dependency graph");
        let manifest = PathBuf::from(pkg["manifest_path"].as_str().unwrap());
        manifest.parent().unwrap().join("fmi-standard2/headers")
    }

    #[test]
    fn the_checked_functions_are_those_of_fmi2_function_types_h() {
        let text = std::fs::read_to_string(header_dir().join("fmi2FunctionTypes.h")).unwrap();
        assert!(text.contains("FMI 2.0.4"), "the headers of FMI 2.0.4");
        // Every "typedef <result> fmi2XxxTYPE(" declares a function type.
        let mut declared = BTreeSet::new();
        for word in text.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')) {
            if let Some(name) = word.strip_suffix("TYPE") {
                if name.starts_with("fmi2") && name.len() > 4 {
                    declared.insert(name.to_string());
                }
            }
        }
        let checked: BTreeSet<String> = FUNCTIONS.iter().map(|s| s.to_string()).collect();
        assert_eq!(checked.len(), FUNCTIONS.len(), "no function listed twice");
        assert_eq!(declared, checked);
        assert_eq!(
            checked.len(),
            44,
            "25 common, 10 model-exchange, 9 co-simulation"
        );
    }

    #[test]
    fn the_packaged_fmus_library_exports_every_fmi2_function() {
        let fmu = std::env::var("SERVO_FMU").unwrap_or_else(|_| {
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../target/fmu/ServoCylinder.fmu"
            )
            .into()
        });
        let import: fmi::fmi2::import::Fmi2Import = fmi::import::from_path(&fmu)
            .unwrap_or_else(|e| panic!("{fmu}: {e} (build it with `cargo fmu --package-only`)"));
        use fmi::traits::FmiImport;
        let binding = import
            .binding("ServoCylinder")
            .expect("the shared library loads");
        let missing: Vec<&str> = resolved(&binding)
            .into_iter()
            .filter(|(_, ok)| !ok)
            .map(|(name, _)| name)
            .collect();
        assert!(missing.is_empty(), "not exported: {missing:?}");
        assert_eq!(resolved(&binding).len(), FUNCTIONS.len());
    }
}
