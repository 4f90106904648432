//! The host of the integration tests: the repository's one FMI host (the fmi-host crate,
//! re-exported here) with its API table filled from the FMU linked into the test process, the
//! model description the FMU ships, and the conveniences the tests share.

#![allow(dead_code, unused_imports)]

use std::ffi::CStr;
use std::sync::LazyLock;

pub use fmi_host::*;

use ev_propulsion::fmi2 as linked;
use ev_propulsion::fmi2::types::*;
use ev_propulsion::fmu::generated::VARIABLES;
use ev_propulsion::fmu::params;

/// `$name as $ty`: every function of the linked crate has exactly the header's type, except
/// fmi2Instantiate, which takes the crate's own fmi2CallbackFunctions.
macro_rules! linked_fn {
    (fmi2Instantiate, $ty:ty) => {
        // SAFETY: the same C signature: the two callback structs are both the header's
        // fmi2CallbackFunctions (repr(C), five pointers in the same order; tests/abi.rs pins the
        // crate's against fmi-sys).
        unsafe {
            std::mem::transmute::<
                unsafe extern "C" fn(
                    Fmi2String,
                    Fmi2Type,
                    Fmi2String,
                    Fmi2String,
                    *const Fmi2CallbackFunctions,
                    Fmi2Boolean,
                    Fmi2Boolean,
                ) -> Fmi2Component,
                $ty,
            >(linked::fmi2Instantiate)
        }
    };
    ($name:ident, $ty:ty) => {
        linked::$name as $ty
    };
}

/// The FMI functions of the crate under test, linked in process.
pub static API: Api = fmi_host::api!(linked_fn);

const _: () =
    assert!(std::mem::size_of::<fmi_host::types::CallbackFunctions>() == std::mem::size_of::<Fmi2CallbackFunctions>());

/// The modelDescription.xml the FMU ships, read by the host; checked against the variable table.
pub static DESCRIPTION: LazyLock<Description> = LazyLock::new(|| {
    let d = Description::parse(ev_propulsion::fmu::MODEL_DESCRIPTION_XML).expect("modelDescription.xml");
    assert_eq!(d.guid, ev_propulsion::fmu::generated::GUID);
    assert_eq!(d.vars.len(), VARIABLES.len());
    for (v, info) in d.vars.iter().zip(VARIABLES.iter()) {
        assert!(v.name == info.name && v.vr == info.vr, "{} / {}", v.name, info.name);
    }
    d
});

/// An instance of the FMU under test.
pub type Fmu = Instance<'static>;

/// The value reference of `name`.
pub fn vr(name: &str) -> u32 {
    DESCRIPTION.vr(name)
}

/// The index of `name` in the variable table (and in the model description).
pub fn index(name: &str) -> usize {
    params::find(name).unwrap_or_else(|| panic!("no variable {name}"))
}

/// The repository as resource location (its params/ are found).
pub fn repo_resources() -> String {
    format!("file://{}", env!("CARGO_MANIFEST_DIR"))
}

/// Instantiates with the repository as resource location; messages are collected.
pub fn instance(name: &str) -> Fmu {
    instance_with(&Options { resources: Some(&repo_resources()), ..Options::new(name) })
}

pub fn instance_with(o: &Options) -> Fmu {
    Instance::new(&API, &DESCRIPTION, o).unwrap_or_else(|e| panic!("{e}"))
}

/// The calling sequence of this FMU's tests.
pub trait Steps {
    /// ParamsFile (if given), setup at t = 0, initialization mode.
    fn setup_and_enter(&self, layout: Option<&str>);
    fn exit_init(&self);
    /// ParamsFile (if given), setup, initialization: StepComplete at t = 0.
    fn init(&self, layout: Option<&str>);
    /// Sets variable `i` of the table (of any type) to `x` (Boolean: x != 0; String: ignored, a
    /// shipped file name is set).
    fn set_var(&self, i: usize, x: f64) -> Fmi2Status;
}

impl Steps for Fmu {
    fn setup_and_enter(&self, layout: Option<&str>) {
        if let Some(l) = layout {
            assert_eq!(self.set_string(&["ParamsFile"], &[l]), FMI2_OK, "{:?}", self.messages());
        }
        assert_eq!(self.setup_experiment(0.0, None), FMI2_OK);
        assert_eq!(self.enter_initialization_mode(), FMI2_OK);
    }

    fn exit_init(&self) {
        assert_eq!(self.exit_initialization_mode(), FMI2_OK, "{:?}", self.messages());
    }

    fn init(&self, layout: Option<&str>) {
        self.setup_and_enter(layout);
        self.exit_init();
    }

    fn set_var(&self, i: usize, x: f64) -> Fmi2Status {
        const SHIPPED: &CStr = c"rwd.toml";
        self.set_index(i, x, SHIPPED)
    }
}
