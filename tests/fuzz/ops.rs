//! The calls a sequence is made of: one [`Op`] per FMI call, with the arguments it is given
//! (valid, NULL, or valid but wrong).

use ev_propulsion::fmu::table::VarType;

#[derive(Clone, Debug)]
pub enum Name {
    Plain,
    Null,
    Empty,
    Long,
    NotUtf8,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Guid {
    Right,
    Null,
    Empty,
    Other,
    NoBraces,
}

#[derive(Clone, Debug)]
pub enum Res {
    Null,
    Repo,
    RepoEncoded,
    Http,
    Garbage,
    Missing,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Funcs {
    Full,
    NoLogger,
    NoMemory,
    Null,
}

#[derive(Clone, Debug)]
pub struct Inst {
    pub name: Name,
    pub fmu_type: u32,
    pub guid: Guid,
    pub res: Res,
    pub funcs: Funcs,
    pub visible: i32,
    pub logging_on: i32,
}

/// How the arrays of a get/set call are passed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ptrs {
    Valid,
    NullVr,
    NullValue,
    /// nvr = 0 with both arrays NULL
    ZeroNull,
}

/// A ParamsFile value.
#[derive(Clone, Debug)]
pub enum Str {
    Shipped(&'static str),
    /// a file of the repository's params/ by absolute path
    RepoAbs(&'static str),
    /// a name that must be refused
    Bad(&'static str),
    /// an existing TOML file that is not a parameter file (the crate's Cargo.toml)
    NotParams,
    NotUtf8,
    Long,
    Null,
}

impl Str {
    pub fn loads(&self) -> bool {
        matches!(self, Str::Shipped(_) | Str::RepoAbs(_))
    }
}

#[derive(Clone, Debug)]
pub enum Time {
    /// the FMU's time
    Now,
    /// the FMU's time plus this
    Off(f64),
    /// this value
    Abs(f64),
}

#[derive(Clone, Debug)]
pub enum Size {
    /// the size fmi2SerializedFMUstateSize gave (or 64 when unknown)
    Exact,
    Less(usize),
    More(usize),
    Zero,
    NullBuffer,
}

#[derive(Clone, Debug)]
pub enum Bytes {
    Exact(usize),
    Truncated(usize, usize),
    Flipped(usize, usize, u8),
    Extended(usize, Vec<u8>),
    Random(Vec<u8>),
    Null(usize),
}

#[derive(Clone, Debug)]
pub enum Op {
    /// instantiate (the live instance if there is none, else a second one freed at once)
    Instantiate(Inst),
    FreeInstance,
    FreeInstanceNull,
    /// the call on a NULL component
    Null(Box<Op>),
    SetDebugLogging {
        on: bool,
        cats: Vec<Option<String>>,
        null_array: bool,
    },
    Setup {
        tol_defined: bool,
        tol: f64,
        start: f64,
        stop_defined: bool,
        stop: f64,
    },
    EnterInit,
    ExitInit,
    Terminate,
    Reset,
    Get {
        ty: VarType,
        vrs: Vec<u32>,
        ptrs: Ptrs,
    },
    SetReal {
        vals: Vec<(u32, f64)>,
        ptrs: Ptrs,
    },
    SetInteger {
        vals: Vec<(u32, i32)>,
        ptrs: Ptrs,
    },
    SetBoolean {
        vals: Vec<(u32, i32)>,
        ptrs: Ptrs,
    },
    SetString {
        vals: Vec<(u32, Str)>,
        ptrs: Ptrs,
    },
    DoStep {
        t: Time,
        h: f64,
        no_prior: i32,
    },
    CancelStep,
    /// 0 fmi2GetStatus, 1 Real, 2 Integer, 3 Boolean, 4 String
    Status {
        func: u8,
        kind: u32,
        null_value: bool,
    },
    /// 0 fmi2GetDirectionalDerivative, 1 fmi2SetRealInputDerivatives,
    /// 2 fmi2GetRealOutputDerivatives
    Unsupported {
        func: u8,
        n: usize,
        null_arrays: bool,
    },
    GetState {
        reuse: Option<usize>,
        null_out: bool,
    },
    SetState {
        k: Option<usize>,
    },
    FreeState {
        k: Option<usize>,
        null_arg: bool,
    },
    StateSize {
        k: Option<usize>,
        null_out: bool,
    },
    Serialize {
        k: Option<usize>,
        size: Size,
    },
    Deserialize {
        bytes: Bytes,
        null_out: bool,
    },
}

#[derive(Clone, Debug)]
pub struct Seq {
    pub first: Inst,
    pub ops: Vec<Op>,
}

pub fn repo_dir() -> &'static str {
    env!("CARGO_MANIFEST_DIR")
}

/// A file of the repository's params/ by absolute path.
pub fn repo_params(f: &str) -> String {
    format!("{}/params/{f}", repo_dir())
}
