//! Call-sequence fuzzing of the exported FMI 2.0 C functions, in process.
//!
//! proptest makes random sequences of FMI calls — every function of the API, illegal orders
//! included, with NULL and valid-but-wrong arguments (unknown value references, `nvr` larger than
//! the variable table, NULL arrays with `nvr > 0`, NaN/±Inf/huge values, bad step sizes and
//! communication points, corrupted FMU-state buffers) — and checks each result against a small
//! reference model of the FMI 2.0 co-simulation state machine and of this FMU's documented error
//! policy (src/fmi2/instance.rs):
//!
//! - every call returns a status allowed for it in the reference state (an illegal order is
//!   `fmi2Error`; `fmi2Fatal` never: it means a caught panic);
//! - every `fmi2Error` on a live instance logs exactly one error message; OK and Warning log none;
//!   Warning, logCalls and logParams messages appear only while their category is on;
//! - a rejected call changes nothing: the values read back are the reference's (inputs clamped,
//!   an invalid Integer input keeps the last valid value, parameters exact);
//! - every Real read is finite, every Integer inside its declared range;
//! - no call hangs (a watchdog ends the process naming the call) and none crosses the boundary
//!   with a panic (the process would abort).
//!
//! The FMU-state functions are accepted as fmi2OK or fmi2Error when called with valid arguments
//! (FMI allows them in every state this FMU reaches), and must be fmi2Error with bad ones
//! (NULL pointers, a too small buffer, a truncated, bit-flipped or random byte buffer). After a
//! successful fmi2SetFMUstate the reference keeps both readings (machine state restored, or only
//! the values) and narrows them by the results that follow.
//!
//! Pointers passed are NULL or valid; never dangling (that is undefined behaviour the FMU cannot
//! detect). Cases: `FUZZ_CASES` (default 2000 sequences of up to 60 calls), seed `FUZZ_SEED`.

use std::ffi::{c_char, c_void, CStr, CString};
use std::io::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use proptest::collection::vec;
use proptest::prelude::*;
use proptest::sample::select;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestError, TestRng, TestRunner};

use ev_propulsion::fmi2::types::*;
use ev_propulsion::fmi2::*;
use ev_propulsion::fmu::generated::{self as g, GUID, LOG_CATEGORIES, N_VARS, VARIABLES};
use ev_propulsion::fmu::params::SHIPPED_FILES;
use ev_propulsion::fmu::table::{Causality, VarType, Variability};
use ev_propulsion::model::Vars;

const OK: Fmi2Status = FMI2_OK;
const WARN: Fmi2Status = FMI2_WARNING;
const ERR: Fmi2Status = FMI2_ERROR;

/// A communication step at least this long (s) may be refused; it must return in bounded time.
const HUGE_STEP: f64 = 1e9;
/// The FMU's tolerance on currentCommunicationPoint (src/model/sim.rs TIME_TOLERANCE).
const TIME_TOLERANCE: f64 = 1e-6;
/// A single call taking longer than this is a hang.
const CALL_LIMIT: Duration = Duration::from_secs(30);

// ------------------------------------------------------------------------------------ logging

#[derive(Debug, Clone)]
struct Logged {
    status: Fmi2Status,
    category: String,
    msg: String,
    well_formed: bool,
}

/// Where the FMU's messages go: `componentEnvironment` points at one of these.
#[derive(Default)]
struct Sink {
    events: Mutex<Vec<Logged>>,
}

/// The FMU always calls `logger(env, name, status, category, "%s", msg)`; Rust cannot define a
/// C-variadic function on stable, so this takes those six arguments and is cast to the variadic
/// type (x86-64 System V passes the fixed arguments in the same registers; see tests/alloc.rs).
unsafe extern "C" fn logger(
    env: *mut c_void,
    name: *const c_char,
    status: Fmi2Status,
    category: *const c_char,
    fmt: *const c_char,
    msg: *const c_char,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: env is the Sink given at instantiation, alive while its instances are.
    let sink = unsafe { &*(env as *const Sink) };
    let text = |p: *const c_char| (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned());
    let fmt = text(fmt);
    let msg = text(msg);
    let well_formed =
        !name.is_null() && fmt.as_deref() == Some("%s") && msg.as_ref().is_some_and(|m| !m.trim().is_empty());
    sink.events.lock().unwrap().push(Logged {
        status,
        category: text(category).unwrap_or_default(),
        msg: msg.unwrap_or_default(),
        well_formed,
    });
}

type Fixed = unsafe extern "C" fn(*mut c_void, *const c_char, Fmi2Status, *const c_char, *const c_char, *const c_char);

fn logger_ptr() -> Fmi2CallbackLogger {
    // SAFETY: see `logger`.
    Some(unsafe {
        std::mem::transmute::<
            Fixed,
            unsafe extern "C" fn(*mut c_void, *const c_char, Fmi2Status, *const c_char, *const c_char, ...),
        >(logger)
    })
}

extern "C" {
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

// ------------------------------------------------------------------------------------ watchdog

/// The call in progress; a thread ends the process if one takes longer than CALL_LIMIT (a hang
/// cannot be turned into a test failure otherwise).
struct Watch {
    busy: Mutex<Option<(Instant, &'static str, f64)>>,
    done: AtomicBool,
}

impl Watch {
    fn start() -> Arc<Watch> {
        let w = Arc::new(Watch { busy: Mutex::new(None), done: AtomicBool::new(false) });
        let w2 = w.clone();
        std::thread::spawn(move || {
            while !w2.done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(250));
                if let Some((t0, func, x)) = *w2.busy.lock().unwrap() {
                    if t0.elapsed() > CALL_LIMIT {
                        // straight to stderr: the test harness captures eprintln! and exit() would drop it
                        let _ = writeln!(
                            std::io::stderr(),
                            "fuzz_calls: {func} (argument {x:e}) did not return within {CALL_LIMIT:?}: the FMU hangs"
                        );
                        std::process::exit(3);
                    }
                }
            }
        });
        w
    }
    fn begin(&self, func: &'static str, x: f64) {
        *self.busy.lock().unwrap() = Some((Instant::now(), func, x));
    }
    fn end(&self) {
        *self.busy.lock().unwrap() = None;
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
    }
}

// ------------------------------------------------------------------------------------ calls

#[derive(Clone, Debug)]
enum Name {
    Plain,
    Null,
    Empty,
    Long,
    NotUtf8,
}

#[derive(Clone, Debug, PartialEq)]
enum Guid {
    Right,
    Null,
    Empty,
    Other,
    NoBraces,
}

#[derive(Clone, Debug)]
enum Res {
    Null,
    Repo,
    RepoEncoded,
    Http,
    Garbage,
    Missing,
}

#[derive(Clone, Debug, PartialEq)]
enum Funcs {
    Full,
    NoLogger,
    NoMemory,
    Null,
}

#[derive(Clone, Debug)]
struct Inst {
    name: Name,
    fmu_type: u32,
    guid: Guid,
    res: Res,
    funcs: Funcs,
    visible: i32,
    logging_on: i32,
}

/// How the arrays of a get/set call are passed.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Ptrs {
    Valid,
    NullVr,
    NullValue,
    /// nvr = 0 with both arrays NULL
    ZeroNull,
}

/// A ParamsFile value.
#[derive(Clone, Debug)]
enum Str {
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
    fn loads(&self) -> bool {
        matches!(self, Str::Shipped(_) | Str::RepoAbs(_))
    }
}

#[derive(Clone, Debug)]
enum Time {
    /// the FMU's time
    Now,
    /// the FMU's time plus this
    Off(f64),
    /// this value
    Abs(f64),
}

#[derive(Clone, Debug)]
enum Size {
    /// the size fmi2SerializedFMUstateSize gave (or 64 when unknown)
    Exact,
    Less(usize),
    More(usize),
    Zero,
    NullBuffer,
}

#[derive(Clone, Debug)]
enum Bytes {
    Exact(usize),
    Truncated(usize, usize),
    Flipped(usize, usize, u8),
    Extended(usize, Vec<u8>),
    Random(Vec<u8>),
    Null(usize),
}

#[derive(Clone, Debug)]
enum Op {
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
struct Seq {
    first: Inst,
    ops: Vec<Op>,
}

// ------------------------------------------------------------------------------------ reference

#[derive(Clone, Copy, Debug, PartialEq)]
enum St {
    Instantiated,
    Init,
    StepComplete,
    Terminated,
}

/// What the reference knows of one instance.
#[derive(Clone, Debug, PartialEq)]
struct Ref {
    st: St,
    start: f64,
    stop: Option<f64>,
    /// the FMU's time (StepComplete, Terminated)
    time: f64,
    /// Does the model build with the current parameters (None: not known yet)?
    build_ok: Option<bool>,
    /// value of every input and parameter (Boolean as 0/1), None where not known (parameters
    /// a file has set, outputs)
    vals: Vec<Option<f64>>,
    host_set: Vec<bool>,
    params_file: Vec<u8>,
    /// out-of-range warning logged and no valid value since (None: not known, after a restore)
    warned: Option<Vec<bool>>,
}

fn start_value(v: &Vars, i: usize) -> Option<f64> {
    let info = &VARIABLES[i];
    if info.causality == Causality::Output {
        return None;
    }
    match info.ty {
        VarType::Real => Some(g::get_real(v, i)),
        VarType::Integer => Some(g::get_integer(v, i) as f64),
        VarType::Boolean => Some(g::get_boolean(v, i) as i32 as f64),
        VarType::String => None,
    }
}

impl Ref {
    fn fresh() -> Ref {
        let v = ev_propulsion::fmu::start_values();
        Ref {
            st: St::Instantiated,
            start: 0.0,
            stop: None,
            time: 0.0,
            build_ok: Some(true),
            vals: (0..N_VARS).map(|i| start_value(&v, i)).collect(),
            host_set: vec![false; N_VARS],
            params_file: v.params_file.as_bytes().to_vec(),
            warned: Some(vec![false; N_VARS]),
        }
    }

    /// May variable i be set in this state (instance.rs `settable`)?
    fn settable(&self, i: usize) -> bool {
        let info = &VARIABLES[i];
        match info.causality {
            Causality::Output => false,
            Causality::Input => true,
            Causality::Parameter => {
                info.variability == Variability::Tunable || matches!(self.st, St::Instantiated | St::Init)
            }
        }
    }

    fn can_set(&self) -> bool {
        matches!(self.st, St::Instantiated | St::Init | St::StepComplete)
    }

    fn can_get(&self) -> bool {
        matches!(self.st, St::Init | St::StepComplete | St::Terminated)
    }

    fn can_get_status(&self) -> bool {
        matches!(self.st, St::StepComplete | St::Terminated)
    }

    /// A parameter was set before initialization: the build may now fail.
    fn touched_params(&mut self) {
        if matches!(self.st, St::Instantiated | St::Init) {
            self.build_ok = None;
        }
    }
}

fn index(ty: VarType, vr: u32) -> Option<usize> {
    match ty {
        VarType::Real => g::index_real(vr),
        VarType::Integer => g::index_integer(vr),
        VarType::Boolean => g::index_boolean(vr),
        VarType::String => g::index_string(vr),
    }
}

/// What a call returned besides its status.
#[derive(Default, Debug)]
struct Obs {
    reals: Vec<f64>,
    ints: Vec<i32>,
    bools: Vec<i32>,
    strs: Vec<Option<Vec<u8>>>,
    real_status: Option<f64>,
    /// the concrete communication point of a doStep
    t: f64,
    /// warning messages logged by the call
    warnings: usize,
}

/// The next reference state if `status` (with `obs`) is a correct outcome of `op` from `r`, for
/// the calls that act on the live instance; `log_warn`: the warning category is on.
fn apply(op: &Op, r: &Ref, status: Fmi2Status, obs: &Obs, log_warn: bool) -> Option<Ref> {
    let unchanged = Some(r.clone());
    let err_only = if status == ERR { unchanged.clone() } else { None };
    match op {
        Op::SetDebugLogging { .. } => {
            // its validity is checked by the caller, which tracks the categories
            unreachable!()
        }
        Op::Setup { start, stop_defined, stop, .. } => {
            if r.st != St::Instantiated || !start.is_finite() || (*stop_defined && (stop.is_nan() || stop < start)) {
                return err_only;
            }
            (status == OK).then(|| Ref { start: *start, stop: stop_defined.then_some(*stop), ..r.clone() })
        }
        Op::EnterInit => {
            if r.st != St::Instantiated {
                return err_only;
            }
            (status == OK).then(|| Ref { st: St::Init, ..r.clone() })
        }
        Op::ExitInit => {
            if r.st != St::Init {
                return err_only;
            }
            match (status, r.build_ok) {
                (OK, Some(true) | None) => {
                    Some(Ref { st: St::StepComplete, time: r.start, build_ok: Some(true), ..r.clone() })
                }
                (ERR, Some(false) | None) => Some(Ref { build_ok: Some(false), ..r.clone() }),
                _ => None,
            }
        }
        Op::Terminate => {
            if r.st != St::StepComplete {
                return err_only;
            }
            (status == OK).then(|| Ref { st: St::Terminated, ..r.clone() })
        }
        Op::Reset => (status == OK).then(Ref::fresh),
        Op::Get { ty, vrs, ptrs } => {
            if !r.can_get() || (matches!(ptrs, Ptrs::NullVr | Ptrs::NullValue) && !vrs.is_empty()) {
                return err_only;
            }
            let vrs: &[u32] = if *ptrs != Ptrs::Valid { &[] } else { vrs };
            let idx: Option<Vec<usize>> = vrs.iter().map(|vr| index(*ty, *vr)).collect();
            let needs_build = r.st == St::Init && *ty != VarType::String;
            let Some(idx) = idx else {
                // an unknown value reference
                return err_only;
            };
            if needs_build {
                match (status, r.build_ok) {
                    (ERR, Some(false)) => return unchanged,
                    (ERR, None) => return Some(Ref { build_ok: Some(false), ..r.clone() }),
                    (OK, Some(false)) => return None,
                    _ => {}
                }
            } else if *ty == VarType::String && r.st == St::Init && r.build_ok != Some(true) && status == ERR {
                // lenient: a String read need not build the model, but may
                return unchanged;
            }
            if status != OK {
                return None;
            }
            // values read back: the reference's where it knows them
            for (k, &i) in idx.iter().enumerate() {
                let got = match ty {
                    VarType::Real => obs.reals[k],
                    VarType::Integer => obs.ints[k] as f64,
                    VarType::Boolean => obs.bools[k] as f64,
                    VarType::String => {
                        if obs.strs[k].as_deref() != Some(&r.params_file[..]) {
                            return None;
                        }
                        continue;
                    }
                };
                if let Some(want) = r.vals[i] {
                    if got != want {
                        return None;
                    }
                }
            }
            let mut n = r.clone();
            if needs_build {
                n.build_ok = Some(true);
            }
            Some(n)
        }
        Op::SetReal { vals, ptrs } => set_numeric(r, VarType::Real, vals, *ptrs, status, obs, log_warn, |i, x| {
            let info = &VARIABLES[i];
            let (lo, hi) = (info.min.unwrap_or(f64::MIN), info.max.unwrap_or(f64::MAX));
            if !x.is_finite() {
                Check::Reject
            } else if x < lo || x > hi || (info.min_exclusive && x == lo) || (info.max_exclusive && x == hi) {
                if info.causality == Causality::Input {
                    Check::Clamp(x.clamp(lo, hi))
                } else {
                    Check::Reject
                }
            } else {
                Check::Fine(x)
            }
        }),
        Op::SetInteger { vals, ptrs } => {
            let vals: Vec<(u32, f64)> = vals.iter().map(|(v, x)| (*v, *x as f64)).collect();
            set_numeric(r, VarType::Integer, &vals, *ptrs, status, obs, log_warn, |i, x| {
                let info = &VARIABLES[i];
                if info.min.is_some_and(|m| x < m) || info.max.is_some_and(|m| x > m) {
                    if info.causality == Causality::Input {
                        Check::Keep
                    } else {
                        Check::Reject
                    }
                } else {
                    Check::Fine(x)
                }
            })
        }
        Op::SetBoolean { vals, ptrs } => {
            let vals: Vec<(u32, f64)> = vals.iter().map(|(v, x)| (*v, (*x != 0) as i32 as f64)).collect();
            set_numeric(r, VarType::Boolean, &vals, *ptrs, status, obs, log_warn, |_, x| Check::Fine(x))
        }
        Op::SetString { vals, ptrs } => {
            if !r.can_set() || (matches!(ptrs, Ptrs::NullVr | Ptrs::NullValue) && !vals.is_empty()) {
                return err_only;
            }
            let vals: &[(u32, Str)] = if *ptrs != Ptrs::Valid { &[] } else { vals };
            for (vr, s) in vals {
                match index(VarType::String, *vr) {
                    Some(i) if r.settable(i) && s.loads() => {}
                    _ => return err_only,
                }
            }
            if status != OK {
                return None;
            }
            let mut n = r.clone();
            for (_, s) in vals {
                n.params_file = match s {
                    Str::Shipped(f) => f.as_bytes().to_vec(),
                    Str::RepoAbs(f) => repo_params(f).into_bytes(),
                    _ => unreachable!(),
                };
                // the file sets every parameter the host has not set
                for (i, info) in VARIABLES.iter().enumerate() {
                    if info.causality == Causality::Parameter && !n.host_set[i] {
                        n.vals[i] = None;
                    }
                }
            }
            if !vals.is_empty() {
                n.touched_params();
            }
            Some(n)
        }
        Op::DoStep { h, .. } => {
            let t = obs.t;
            if r.st != St::StepComplete
                || !(h.is_finite() && *h > 0.0)
                || !t.is_finite()
                || (t - r.time).abs() > TIME_TOLERANCE
            {
                return err_only;
            }
            let next = Ref { time: r.time + h, ..r.clone() };
            let beyond_stop = r.stop.is_some_and(|s| r.time + h > s + TIME_TOLERANCE);
            match status {
                OK => Some(next),
                // a huge step, or one past the stop time, may be refused
                ERR if *h >= HUGE_STEP || beyond_stop => unchanged,
                _ => None,
            }
        }
        Op::CancelStep | Op::Unsupported { .. } => err_only,
        Op::Status { func, kind, null_value } => {
            if !r.can_get_status() || *null_value {
                return err_only;
            }
            let fine = match func {
                0 => *kind == FMI2_DO_STEP_STATUS,
                1 => *kind == FMI2_LAST_SUCCESSFUL_TIME,
                3 => *kind == FMI2_TERMINATED,
                // no Integer status exists; the String one (pending status) never applies
                _ => false,
            };
            if !fine {
                return err_only;
            }
            if status != OK {
                return None;
            }
            if *func == 1 && obs.real_status.is_none_or(|t| (t - r.time).abs() > 1e-9 * (1.0 + r.time.abs())) {
                return None;
            }
            unchanged
        }
        Op::Instantiate(_) | Op::FreeInstance | Op::FreeInstanceNull | Op::Null(_) => unreachable!(),
        Op::GetState { .. }
        | Op::SetState { .. }
        | Op::FreeState { .. }
        | Op::StateSize { .. }
        | Op::Serialize { .. }
        | Op::Deserialize { .. } => unreachable!("handled by the runner"),
    }
}

enum Check {
    Fine(f64),
    Clamp(f64),
    /// an invalid Integer input: the last valid value stays
    Keep,
    Reject,
}

#[allow(clippy::too_many_arguments)]
fn set_numeric(
    r: &Ref,
    ty: VarType,
    vals: &[(u32, f64)],
    ptrs: Ptrs,
    status: Fmi2Status,
    obs: &Obs,
    log_warn: bool,
    check: impl Fn(usize, f64) -> Check,
) -> Option<Ref> {
    let err_only = (status == ERR).then(|| r.clone());
    if !r.can_set() || (matches!(ptrs, Ptrs::NullVr | Ptrs::NullValue) && !vals.is_empty()) {
        return err_only;
    }
    let vals: &[(u32, f64)] = if ptrs != Ptrs::Valid { &[] } else { vals };
    let mut n = r.clone();
    let mut warn = false;
    let mut new_warnings = 0;
    let mut params = false;
    for (vr, x) in vals {
        let Some(i) = index(ty, *vr) else { return err_only };
        if !r.settable(i) {
            return err_only;
        }
        params |= VARIABLES[i].causality == Causality::Parameter;
        let (value, valid) = match check(i, *x) {
            Check::Reject => return err_only,
            Check::Fine(v) => (Some(v), true),
            Check::Clamp(v) => (Some(v), false),
            Check::Keep => (None, false),
        };
        warn |= !valid;
        if let Some(w) = n.warned.as_mut() {
            if valid {
                w[i] = false;
            } else if !w[i] {
                w[i] = true;
                new_warnings += 1;
            }
        }
        if let Some(v) = value {
            n.vals[i] = Some(v);
            n.host_set[i] = true;
        }
    }
    if status != if warn { WARN } else { OK } {
        return None;
    }
    if n.warned.is_some() && obs.warnings != if log_warn { new_warnings } else { 0 } {
        return None;
    }
    if params {
        n.touched_params();
    }
    Some(n)
}

// ------------------------------------------------------------------------------------ runner

/// An FMU state the runner holds, with what the reference knew when it was taken.
struct Held {
    ptr: Fmi2FmuState,
    snap: Vec<Ref>,
    size: Option<usize>,
}

/// A serialized FMU state.
struct Ser {
    bytes: Vec<u8>,
    /// the buffer is exactly the size the FMU asked for
    exact: bool,
    snap: Vec<Ref>,
}

fn repo_dir() -> &'static str {
    env!("CARGO_MANIFEST_DIR")
}

fn repo_params(f: &str) -> String {
    format!("{}/params/{f}", repo_dir())
}

fn str_bytes(s: &Str) -> Option<Vec<u8>> {
    Some(match s {
        Str::Shipped(f) | Str::Bad(f) => f.as_bytes().to_vec(),
        Str::RepoAbs(f) => repo_params(f).into_bytes(),
        Str::NotParams => format!("{}/Cargo.toml", repo_dir()).into_bytes(),
        Str::NotUtf8 => b"rwd\xff\xfe.toml".to_vec(),
        Str::Long => vec![b'a'; 10_000],
        Str::Null => return None,
    })
}

struct Runner {
    sink: Box<Sink>,
    watch: Arc<Watch>,
    c: Fmi2Component,
    has_logger: bool,
    log_on: [bool; 5],
    cands: Vec<Ref>,
    held: Vec<Held>,
    sers: Vec<Ser>,
    calls: usize,
    /// per function: how often each status came back
    stats: Stats,
}

type Stats = std::collections::BTreeMap<&'static str, [usize; 6]>;

fn cat_index(name: &str) -> Option<usize> {
    LOG_CATEGORIES.iter().position(|c| *c == name)
}

macro_rules! check {
    ($cond:expr, $($arg:tt)*) => {
        if !$cond {
            return Err(TestCaseError::fail(format!($($arg)*)));
        }
    };
}

impl Runner {
    fn new(watch: Arc<Watch>) -> Runner {
        Runner {
            sink: Box::default(),
            watch,
            c: std::ptr::null_mut(),
            has_logger: false,
            log_on: [true; 5],
            cands: vec![],
            held: vec![],
            sers: vec![],
            calls: 0,
            stats: Stats::new(),
        }
    }

    fn drain(&self) -> Vec<Logged> {
        std::mem::take(&mut *self.sink.events.lock().unwrap())
    }

    fn call<T: Into<Outcome> + Copy>(&mut self, func: &'static str, x: f64, f: impl FnOnce() -> T) -> T {
        self.calls += 1;
        self.watch.begin(func, x);
        let r = f();
        self.watch.end();
        let slot = match r.into() {
            Outcome::Status(s) => (s as usize).min(5),
            Outcome::Done => 0,
        };
        let func = if self.c.is_null() && func != "fmi2Instantiate" { "(NULL instance)" } else { func };
        self.stats.entry(func).or_default()[slot] += 1;
        r
    }

    /// fmi2Instantiate of `v`: the new component, checked against the expectation.
    fn instantiate(&mut self, v: &Inst) -> Result<Fmi2Component, TestCaseError> {
        let name = match v.name {
            Name::Plain => Some(CString::new("fuzz").unwrap()),
            Name::Null => None,
            Name::Empty => Some(CString::default()),
            Name::Long => Some(CString::new(vec![b'n'; 5000]).unwrap()),
            Name::NotUtf8 => Some(CString::new(b"fu\xffzz".to_vec()).unwrap()),
        };
        let guid = match v.guid {
            Guid::Right => Some(CString::new(GUID).unwrap()),
            Guid::Null => None,
            Guid::Empty => Some(CString::default()),
            Guid::Other => Some(CString::new("{00000000-0000-0000-0000-000000000000}").unwrap()),
            Guid::NoBraces => Some(CString::new(GUID.trim_matches(|c| c == '{' || c == '}')).unwrap()),
        };
        let res = match v.res {
            Res::Null => None,
            Res::Repo => Some(format!("file://{}", repo_dir())),
            Res::RepoEncoded => {
                Some(format!("file://{}", repo_dir().bytes().map(|b| format!("%{b:02X}")).collect::<String>()))
            }
            Res::Http => Some("http://example.com/resources".to_owned()),
            Res::Garbage => Some("file:///%zz%".to_owned()),
            Res::Missing => Some("file:///nonexistent/dir/resources".to_owned()),
        }
        .map(|s| CString::new(s).unwrap());
        let cb = Fmi2CallbackFunctions {
            logger: if v.funcs == Funcs::NoLogger { None } else { logger_ptr() },
            allocate_memory: if v.funcs == Funcs::NoMemory { None } else { Some(calloc) },
            free_memory: if v.funcs == Funcs::NoMemory { None } else { Some(free) },
            step_finished: None,
            component_environment: &*self.sink as *const Sink as *mut c_void,
        };
        let p = |s: &Option<CString>| s.as_ref().map_or(std::ptr::null(), |s| s.as_ptr());
        let funcs: *const Fmi2CallbackFunctions = if v.funcs == Funcs::Null { std::ptr::null() } else { &cb };
        let c = self.call("fmi2Instantiate", v.fmu_type as f64, || unsafe {
            fmi2Instantiate(p(&name), v.fmu_type, p(&guid), p(&res), funcs, v.visible, v.logging_on)
        });
        let events = self.drain();
        let valid = v.fmu_type == FMI2_CO_SIMULATION && v.guid == Guid::Right && v.funcs != Funcs::Null;
        if v.funcs == Funcs::NoMemory {
            // FMI 2.0 requires allocateMemory/freeMemory: refusing is as fine as not using them
            check!(valid || c.is_null(), "{v:?} was accepted");
        } else {
            check!(valid != c.is_null(), "{v:?} gave {c:?}");
        }
        check!(events.iter().all(|e| e.well_formed), "malformed log message: {events:?}");
        check!(events.iter().all(|e| e.status != FMI2_FATAL), "fatal: {events:?}");
        if v.funcs == Funcs::Full || v.funcs == Funcs::NoMemory {
            let errors = events.iter().filter(|e| e.status == ERR).count();
            check!(errors == c.is_null() as usize, "{v:?}: {errors} error messages: {events:?}");
        } else {
            check!(events.is_empty(), "{v:?} logged without a logger: {events:?}");
        }
        Ok(c)
    }

    fn free_live(&mut self) {
        // held states belong to the instance: free them first (the FMU may refuse)
        for mut h in std::mem::take(&mut self.held) {
            let c = self.c;
            self.call("fmi2FreeFMUstate", 0.0, || unsafe { fmi2FreeFMUstate(c, &mut h.ptr) });
        }
        let c = self.c;
        self.call("fmi2FreeInstance", 0.0, || unsafe { fmi2FreeInstance(c) });
        self.drain();
        self.c = std::ptr::null_mut();
        self.cands.clear();
    }

    fn run(&mut self, seq: &Seq) -> Result<(), TestCaseError> {
        self.exec(&Op::Instantiate(seq.first.clone()))?;
        for (k, op) in seq.ops.iter().enumerate() {
            self.exec(op).map_err(|e| TestCaseError::fail(format!("call {k} ({op:?}): {e}")))?;
        }
        if !self.c.is_null() {
            self.free_live();
        }
        Ok(())
    }

    fn exec(&mut self, op: &Op) -> Result<(), TestCaseError> {
        match op {
            Op::Instantiate(v) => {
                let c = self.instantiate(v)?;
                if c.is_null() {
                    return Ok(());
                }
                if self.c.is_null() {
                    self.c = c;
                    self.has_logger = v.funcs != Funcs::NoLogger;
                    let on = v.logging_on != FMI2_FALSE;
                    self.log_on = [true, true, true, on, on];
                    self.cands = vec![Ref::fresh()];
                } else {
                    // a second instance, freed at once: the first must not notice
                    self.call("fmi2FreeInstance", 0.0, || unsafe { fmi2FreeInstance(c) });
                    self.drain();
                }
                Ok(())
            }
            Op::FreeInstance => {
                if !self.c.is_null() {
                    self.free_live();
                }
                Ok(())
            }
            Op::FreeInstanceNull => {
                self.call("fmi2FreeInstance", 0.0, || unsafe { fmi2FreeInstance(std::ptr::null_mut()) });
                Ok(())
            }
            Op::Null(inner)
                if matches!(**inner, Op::Instantiate(_) | Op::FreeInstance | Op::FreeInstanceNull | Op::Null(_)) =>
            {
                self.exec(inner)
            }
            Op::Null(inner) => {
                let live = std::mem::replace(&mut self.c, std::ptr::null_mut());
                let r = self.exec_call(inner);
                self.c = live;
                r
            }
            _ => self.exec_call(op),
        }
    }

    /// One call of the FMI API on the live instance (or on NULL when there is none).
    fn exec_call(&mut self, op: &Op) -> Result<(), TestCaseError> {
        let c = self.c;
        let mut obs = Obs::default();
        let status = match op {
            Op::SetDebugLogging { on, cats, null_array } => {
                let owned: Vec<Option<CString>> =
                    cats.iter().map(|s| s.as_ref().map(|s| CString::new(s.as_str()).unwrap())).collect();
                let ptrs: Vec<Fmi2String> =
                    owned.iter().map(|s| s.as_ref().map_or(std::ptr::null(), |s| s.as_ptr())).collect();
                let arr = if *null_array { std::ptr::null() } else { ptrs.as_ptr() };
                self.call("fmi2SetDebugLogging", 0.0, || unsafe { fmi2SetDebugLogging(c, *on as i32, ptrs.len(), arr) })
            }
            Op::Setup { tol_defined, tol, start, stop_defined, stop } => {
                self.call("fmi2SetupExperiment", *start, || unsafe {
                    fmi2SetupExperiment(c, *tol_defined as i32, *tol, *start, *stop_defined as i32, *stop)
                })
            }
            Op::EnterInit => {
                self.call("fmi2EnterInitializationMode", 0.0, || unsafe { fmi2EnterInitializationMode(c) })
            }
            Op::ExitInit => self.call("fmi2ExitInitializationMode", 0.0, || unsafe { fmi2ExitInitializationMode(c) }),
            Op::Terminate => self.call("fmi2Terminate", 0.0, || unsafe { fmi2Terminate(c) }),
            Op::Reset => self.call("fmi2Reset", 0.0, || unsafe { fmi2Reset(c) }),
            Op::Get { ty, vrs, ptrs } => {
                let n = if *ptrs == Ptrs::ZeroNull { 0 } else { vrs.len() };
                let vr = if matches!(ptrs, Ptrs::NullVr | Ptrs::ZeroNull) { std::ptr::null() } else { vrs.as_ptr() };
                let null_val = matches!(ptrs, Ptrs::NullValue | Ptrs::ZeroNull);
                macro_rules! get {
                    ($f:ident, $field:ident, $init:expr) => {{
                        obs.$field = vec![$init; vrs.len()];
                        let out = if null_val { std::ptr::null_mut() } else { obs.$field.as_mut_ptr() };
                        let s = self.call(stringify!($f), n as f64, || unsafe { $f(c, vr, n, out) });
                        obs.$field.truncate(n);
                        s
                    }};
                }
                match ty {
                    VarType::Real => get!(fmi2GetReal, reals, f64::NAN),
                    VarType::Integer => get!(fmi2GetInteger, ints, i32::MIN),
                    VarType::Boolean => get!(fmi2GetBoolean, bools, -7),
                    VarType::String => {
                        let mut out: Vec<Fmi2String> = vec![std::ptr::null(); vrs.len()];
                        let p = if null_val { std::ptr::null_mut() } else { out.as_mut_ptr() };
                        let s = self.call("fmi2GetString", n as f64, || unsafe { fmi2GetString(c, vr, n, p) });
                        if s == OK {
                            // valid until the next call on the instance: copied now
                            obs.strs = out[..n]
                                .iter()
                                .map(|p| (!p.is_null()).then(|| unsafe { CStr::from_ptr(*p) }.to_bytes().to_vec()))
                                .collect();
                        }
                        s
                    }
                }
            }
            Op::SetReal { vals, ptrs } => {
                let (vr, x): (Vec<u32>, Vec<f64>) = vals.iter().copied().unzip();
                let (n, vp, xp) = arrays(&vr, &x, *ptrs);
                self.call("fmi2SetReal", n as f64, || unsafe { fmi2SetReal(c, vp, n, xp) })
            }
            Op::SetInteger { vals, ptrs } => {
                let (vr, x): (Vec<u32>, Vec<i32>) = vals.iter().copied().unzip();
                let (n, vp, xp) = arrays(&vr, &x, *ptrs);
                self.call("fmi2SetInteger", n as f64, || unsafe { fmi2SetInteger(c, vp, n, xp) })
            }
            Op::SetBoolean { vals, ptrs } => {
                let (vr, x): (Vec<u32>, Vec<i32>) = vals.iter().copied().unzip();
                let (n, vp, xp) = arrays(&vr, &x, *ptrs);
                self.call("fmi2SetBoolean", n as f64, || unsafe { fmi2SetBoolean(c, vp, n, xp) })
            }
            Op::SetString { vals, ptrs } => {
                let vr: Vec<u32> = vals.iter().map(|(v, _)| *v).collect();
                let owned: Vec<Option<CString>> =
                    vals.iter().map(|(_, s)| str_bytes(s).map(|b| CString::new(b).unwrap())).collect();
                let x: Vec<Fmi2String> =
                    owned.iter().map(|s| s.as_ref().map_or(std::ptr::null(), |s| s.as_ptr())).collect();
                let (n, vp, xp) = arrays(&vr, &x, *ptrs);
                self.call("fmi2SetString", n as f64, || unsafe { fmi2SetString(c, vp, n, xp) })
            }
            Op::DoStep { t, h, no_prior } => {
                let now = self.cands.first().map_or(0.0, |r| r.time);
                obs.t = match t {
                    Time::Now => now,
                    Time::Off(d) => now + d,
                    Time::Abs(x) => *x,
                };
                let tt = obs.t;
                self.call("fmi2DoStep", *h, || unsafe { fmi2DoStep(c, tt, *h, *no_prior) })
            }
            Op::CancelStep => self.call("fmi2CancelStep", 0.0, || unsafe { fmi2CancelStep(c) }),
            Op::Status { func, kind, null_value } => {
                let mut s: Fmi2Status = 77;
                let mut x = f64::NAN;
                let mut i: Fmi2Integer = 0;
                let mut b: Fmi2Boolean = 7;
                let mut st: Fmi2String = std::ptr::null();
                let nv = *null_value;
                let k = *kind;
                let r = self.call("fmi2Get*Status", *func as f64, || unsafe {
                    match func {
                        0 => fmi2GetStatus(c, k, if nv { std::ptr::null_mut() } else { &mut s }),
                        1 => fmi2GetRealStatus(c, k, if nv { std::ptr::null_mut() } else { &mut x }),
                        2 => fmi2GetIntegerStatus(c, k, if nv { std::ptr::null_mut() } else { &mut i }),
                        3 => fmi2GetBooleanStatus(c, k, if nv { std::ptr::null_mut() } else { &mut b }),
                        _ => fmi2GetStringStatus(c, k, if nv { std::ptr::null_mut() } else { &mut st }),
                    }
                });
                if r == OK {
                    match func {
                        0 => check!(s == OK, "fmi2GetStatus gave the step status {s}"),
                        1 => obs.real_status = Some(x),
                        3 => check!(b == FMI2_FALSE, "fmi2GetBooleanStatus(fmi2Terminated) = {b}"),
                        _ => {}
                    }
                }
                r
            }
            Op::Unsupported { func, n, null_arrays } => {
                let vr = vec![0u32; *n];
                let order = vec![1i32; *n];
                let mut x = vec![0.0f64; *n];
                let (vp, op_, xp) = if *null_arrays {
                    (std::ptr::null(), std::ptr::null(), std::ptr::null_mut())
                } else {
                    (vr.as_ptr(), order.as_ptr(), x.as_mut_ptr())
                };
                let n = *n;
                self.call("fmi2 unsupported", *func as f64, || unsafe {
                    match func {
                        0 => fmi2GetDirectionalDerivative(c, vp, n, vp, n, xp, xp),
                        1 => fmi2SetRealInputDerivatives(c, vp, n, op_, xp),
                        _ => fmi2GetRealOutputDerivatives(c, vp, n, op_, xp),
                    }
                })
            }
            Op::GetState { .. }
            | Op::SetState { .. }
            | Op::FreeState { .. }
            | Op::StateSize { .. }
            | Op::Serialize { .. }
            | Op::Deserialize { .. } => {
                return self.exec_state(op);
            }
            Op::Instantiate(_) | Op::FreeInstance | Op::FreeInstanceNull | Op::Null(_) => unreachable!(),
        };
        let events = self.drain();
        self.judge(op, status, obs, events)
    }

    /// Checks a call's status and messages against the reference, and moves it on.
    fn judge(&mut self, op: &Op, status: Fmi2Status, mut obs: Obs, events: Vec<Logged>) -> Result<(), TestCaseError> {
        check!(status != FMI2_FATAL, "fmi2Fatal (a caught panic): {events:?}");
        check!(status <= FMI2_PENDING, "status {status} is no fmi2Status");
        if self.c.is_null() {
            check!(status == ERR, "status {status} on a NULL instance");
            check!(events.is_empty(), "messages on a NULL instance: {events:?}");
            return Ok(());
        }
        if let Op::Get { ty: VarType::Real, .. } = op {
            if status == OK {
                check!(obs.reals.iter().all(|x| x.is_finite()), "non-finite Real read: {:?}", obs.reals);
            }
        }
        if let Op::Get { ty: VarType::Integer, vrs, .. } = op {
            if status == OK {
                for (vr, x) in vrs.iter().zip(&obs.ints) {
                    let info = &VARIABLES[g::index_integer(*vr).unwrap()];
                    let f = *x as f64;
                    check!(
                        !info.min.is_some_and(|m| f < m) && !info.max.is_some_and(|m| f > m),
                        "{} = {x} is outside its range",
                        info.name
                    );
                }
            }
        }
        if let Op::Get { ty: VarType::Boolean, .. } = op {
            if status == OK {
                check!(obs.bools.iter().all(|b| *b == 0 || *b == 1), "Boolean read not 0/1: {:?}", obs.bools);
            }
        }
        // the messages
        check!(events.iter().all(|e| e.status != FMI2_FATAL), "fatal message: {events:?}");
        check!(events.iter().all(|e| e.well_formed), "malformed message: {events:?}");
        if self.has_logger {
            let errors = events.iter().filter(|e| e.status == ERR).count();
            check!(errors == (status == ERR) as usize, "status {status} with {errors} error messages: {events:?}");
            for e in &events {
                let cat = cat_index(&e.category);
                check!(cat.is_some(), "unknown category {:?}", e.category);
                let cat = cat.unwrap();
                let expected_cat = match e.status {
                    ERR => cat == 1,
                    WARN => cat == 0,
                    OK => cat == 3 || cat == 4,
                    _ => false,
                };
                check!(expected_cat, "message of status {} in category {}: {}", e.status, e.category, e.msg);
                check!(cat == 1 || self.log_on[cat], "category {} is off, yet: {}", e.category, e.msg);
            }
            obs.warnings = events.iter().filter(|e| e.status == WARN).count();
            if status == OK {
                check!(obs.warnings == 0, "fmi2OK with warnings: {events:?}");
            }
        } else {
            check!(events.is_empty(), "messages without a logger: {events:?}");
        }
        if let Op::SetDebugLogging { on, cats, null_array } = op {
            let valid = (!*null_array || cats.is_empty())
                && cats.len() <= 8
                && cats.iter().all(|c| c.as_deref().is_some_and(|c| cat_index(c).is_some()));
            check!(status == if valid { OK } else { ERR }, "status {status}, expected valid = {valid}");
            if valid {
                if cats.is_empty() {
                    self.log_on = [*on; 5];
                } else {
                    for c in cats {
                        self.log_on[cat_index(c.as_deref().unwrap()).unwrap()] = *on;
                    }
                }
            }
            return Ok(());
        }
        let log_warn = self.has_logger && self.log_on[0];
        let mut next: Vec<Ref> = self.cands.iter().filter_map(|r| apply(op, r, status, &obs, log_warn)).collect();
        next.dedup();
        check!(
            !next.is_empty(),
            "status {status} (obs {obs:?}) is wrong for every reading of the reference: {:?}; messages {events:?}",
            self.cands.iter().map(|r| (r.st, r.time, r.build_ok)).collect::<Vec<_>>()
        );
        self.cands = next;
        Ok(())
    }

    /// The FMU-state functions.
    fn exec_state(&mut self, op: &Op) -> Result<(), TestCaseError> {
        let c = self.c;
        let pick = |k: &Option<usize>, n: usize| k.filter(|_| n > 0).map(|k| k % n);
        // (status, arguments valid, OK is an allowed answer)
        let (status, valid) = match op {
            Op::GetState { reuse, null_out } => {
                let k = pick(reuse, self.held.len());
                let mut p: Fmi2FmuState = k.map_or(std::ptr::null_mut(), |k| self.held[k].ptr);
                let out: *mut Fmi2FmuState = if *null_out { std::ptr::null_mut() } else { &mut p };
                let s = self.call("fmi2GetFMUstate", 0.0, || unsafe { fmi2GetFMUstate(c, out) });
                if let Some(k) = k.filter(|_| !c.is_null() && !*null_out) {
                    if s == OK && p != self.held[k].ptr {
                        // not reused in place: the FMU has taken the old one back (FMI 2.0 2.1.8)
                        self.held.remove(k);
                    }
                    // refused: an fmi2Error changes nothing, the state is still ours
                }
                if s == OK && !*null_out && !c.is_null() {
                    check!(!p.is_null(), "fmi2GetFMUstate OK with a NULL state");
                    if let Some(h) = self.held.iter_mut().find(|h| h.ptr == p) {
                        h.snap = self.cands.clone();
                        h.size = None;
                    } else {
                        self.held.push(Held { ptr: p, snap: self.cands.clone(), size: None });
                    }
                }
                (s, !*null_out)
            }
            Op::SetState { k } => {
                let k = pick(k, self.held.len());
                let p = k.map_or(std::ptr::null_mut(), |k| self.held[k].ptr);
                let s = self.call("fmi2SetFMUstate", 0.0, || unsafe { fmi2SetFMUstate(c, p) });
                if s == OK && !c.is_null() {
                    if let Some(k) = k {
                        // restored: the machine state too, or only the values
                        let mut next = vec![];
                        for cur in &self.cands {
                            for saved in &self.held[k].snap {
                                let full = Ref { warned: None, ..saved.clone() };
                                let values = Ref { st: cur.st, ..full.clone() };
                                for r in [full, values] {
                                    if !next.contains(&r) {
                                        next.push(r);
                                    }
                                }
                            }
                        }
                        self.cands = next;
                    }
                }
                (s, k.is_some())
            }
            Op::FreeState { k, null_arg } => {
                let k = pick(k, self.held.len());
                let mut p = k.map_or(std::ptr::null_mut(), |k| self.held[k].ptr);
                let arg: *mut Fmi2FmuState = if *null_arg { std::ptr::null_mut() } else { &mut p };
                let s = self.call("fmi2FreeFMUstate", 0.0, || unsafe { fmi2FreeFMUstate(c, arg) });
                // refused: an fmi2Error changes nothing, the state is freed with the others
                if let Some(k) = k.filter(|_| !*null_arg && !c.is_null() && s == OK) {
                    check!(p.is_null(), "fmi2FreeFMUstate OK did not set the state to NULL");
                    self.held.remove(k);
                }
                // freeing NULL is ignored (FMI 2.0 2.1.8): OK or Error are both fine
                (s, true)
            }
            Op::StateSize { k, null_out } => {
                let k = pick(k, self.held.len());
                let p = k.map_or(std::ptr::null_mut(), |k| self.held[k].ptr);
                let mut size = usize::MAX;
                let out: *mut usize = if *null_out { std::ptr::null_mut() } else { &mut size };
                let s =
                    self.call("fmi2SerializedFMUstateSize", 0.0, || unsafe { fmi2SerializedFMUstateSize(c, p, out) });
                if s == OK && !c.is_null() && !*null_out {
                    if let Some(k) = k {
                        check!(size > 0 && size < 1 << 30, "serialized size {size}");
                        self.held[k].size = Some(size);
                    }
                }
                (s, k.is_some() && !*null_out)
            }
            Op::Serialize { k, size } => {
                let k = pick(k, self.held.len());
                let p = k.map_or(std::ptr::null_mut(), |k| self.held[k].ptr);
                if let (Some(k), Size::Exact, false) = (k, size, c.is_null()) {
                    if self.held[k].size.is_none() {
                        // as a host would: ask for the size first (any answer is fine here)
                        let mut n = 0usize;
                        let s = self.call("fmi2SerializedFMUstateSize", 0.0, || unsafe {
                            fmi2SerializedFMUstateSize(c, p, &mut n)
                        });
                        let events = self.drain();
                        check!(s == OK || s == ERR, "fmi2SerializedFMUstateSize: status {s}: {events:?}");
                        if s == OK {
                            check!(n > 0 && n < 1 << 30, "serialized size {n}");
                            self.held[k].size = Some(n);
                        }
                    }
                }
                let known = k.and_then(|k| self.held[k].size);
                let base = known.unwrap_or(64);
                let n = match size {
                    Size::Exact | Size::NullBuffer => base,
                    Size::Less(d) => base.saturating_sub(1 + d % base.max(1)),
                    Size::More(d) => base + 1 + d,
                    Size::Zero => 0,
                };
                let mut buf = vec![0u8; n];
                let bp = if matches!(size, Size::NullBuffer) { std::ptr::null_mut() } else { buf.as_mut_ptr() };
                let s = self.call("fmi2SerializeFMUstate", n as f64, || unsafe {
                    fmi2SerializeFMUstate(c, p, bp as *mut Fmi2Byte, n)
                });
                let valid = k.is_some()
                    && !matches!(size, Size::NullBuffer | Size::Zero)
                    && !(known.is_some() && matches!(size, Size::Less(_)));
                if s == OK && !c.is_null() && valid {
                    let k = k.unwrap();
                    self.sers.push(Ser {
                        bytes: buf,
                        exact: known.is_some() && matches!(size, Size::Exact),
                        snap: self.held[k].snap.clone(),
                    });
                }
                (s, valid)
            }
            Op::Deserialize { bytes, null_out } => {
                let pick_ser = |j: &usize| (!self.sers.is_empty()).then(|| &self.sers[j % self.sers.len()]);
                // (buffer, acceptable, the reference's states for it)
                let (buf, acceptable, snap): (Option<Vec<u8>>, bool, Vec<Ref>) = match bytes {
                    Bytes::Exact(j) => match pick_ser(j) {
                        Some(s) => (Some(s.bytes.clone()), true, s.snap.clone()),
                        None => (None, false, vec![]),
                    },
                    Bytes::Truncated(j, cut) => match pick_ser(j) {
                        Some(s) if s.exact && !s.bytes.is_empty() => {
                            let keep = cut % s.bytes.len();
                            (Some(s.bytes[..keep].to_vec()), false, vec![])
                        }
                        _ => (Some(vec![1, 2, 3]), false, vec![]),
                    },
                    Bytes::Flipped(j, at, x) => match pick_ser(j) {
                        Some(s) if s.exact && !s.bytes.is_empty() => {
                            let mut b = s.bytes.clone();
                            let at = at % b.len();
                            b[at] ^= (*x).max(1);
                            (Some(b), false, vec![])
                        }
                        _ => (Some(vec![0xff; 16]), false, vec![]),
                    },
                    Bytes::Extended(j, tail) => match pick_ser(j) {
                        Some(s) => {
                            let mut b = s.bytes.clone();
                            b.extend_from_slice(tail);
                            (Some(b), true, s.snap.clone())
                        }
                        None => (Some(tail.clone()), false, vec![]),
                    },
                    Bytes::Random(b) => (Some(b.clone()), false, vec![]),
                    Bytes::Null(_) => (None, false, vec![]),
                };
                let n = match (bytes, &buf) {
                    (Bytes::Null(n), _) => *n,
                    (_, Some(b)) => b.len(),
                    _ => 0,
                };
                let bp = buf.as_ref().map_or(std::ptr::null(), |b| b.as_ptr());
                let mut p: Fmi2FmuState = std::ptr::null_mut();
                let out: *mut Fmi2FmuState = if *null_out { std::ptr::null_mut() } else { &mut p };
                let s = self.call("fmi2DeSerializeFMUstate", n as f64, || unsafe {
                    fmi2DeSerializeFMUstate(c, bp as *const Fmi2Byte, n, out)
                });
                let valid = acceptable && !*null_out;
                if s == OK && valid && !c.is_null() {
                    check!(!p.is_null(), "fmi2DeSerializeFMUstate OK with a NULL state");
                    self.held.push(Held { ptr: p, snap, size: None });
                }
                (s, valid)
            }
            _ => unreachable!(),
        };
        let events = self.drain();
        check!(status != FMI2_FATAL, "fmi2Fatal (a caught panic): {events:?}");
        if self.c.is_null() {
            check!(status == ERR, "status {status} on a NULL instance");
            return Ok(());
        }
        check!(events.iter().all(|e| e.well_formed && e.status != FMI2_FATAL), "bad message: {events:?}");
        if valid {
            check!(status == OK || status == ERR, "status {status} with valid arguments");
        } else {
            check!(status == ERR, "status {status} with invalid arguments (NULL, too small, corrupted or foreign)");
        }
        if self.has_logger {
            let errors = events.iter().filter(|e| e.status == ERR).count();
            check!(errors == (status == ERR) as usize, "status {status} with {errors} error messages: {events:?}");
        }
        Ok(())
    }
}

/// What a call returned, for the statistics.
enum Outcome {
    Status(Fmi2Status),
    Done,
}

impl From<Fmi2Status> for Outcome {
    fn from(s: Fmi2Status) -> Self {
        Outcome::Status(s)
    }
}

impl From<()> for Outcome {
    fn from(_: ()) -> Self {
        Outcome::Done
    }
}

impl From<Fmi2Component> for Outcome {
    fn from(c: Fmi2Component) -> Self {
        Outcome::Status(if c.is_null() { ERR } else { OK })
    }
}

/// The (nvr, vr pointer, value pointer) of a get/set call.
fn arrays<T>(vr: &[u32], x: &[T], ptrs: Ptrs) -> (usize, *const u32, *const T) {
    match ptrs {
        Ptrs::Valid => (vr.len(), vr.as_ptr(), x.as_ptr()),
        Ptrs::NullVr => (vr.len(), std::ptr::null(), x.as_ptr()),
        Ptrs::NullValue => (vr.len(), vr.as_ptr(), std::ptr::null()),
        Ptrs::ZeroNull => (0, std::ptr::null(), std::ptr::null()),
    }
}

// ------------------------------------------------------------------------------------ strategies

fn indices(ty: VarType) -> Vec<usize> {
    (0..N_VARS).filter(|&i| VARIABLES[i].ty == ty).collect()
}

/// A value reference of type `ty`: mostly a known one (inputs favoured), sometimes unknown.
fn vr_strategy(ty: VarType) -> impl Strategy<Value = (u32, Option<usize>)> {
    let all = indices(ty);
    let inputs: Vec<usize> = all.iter().copied().filter(|&i| VARIABLES[i].causality == Causality::Input).collect();
    let inputs = if inputs.is_empty() { all.clone() } else { inputs };
    let known = move |v: Vec<usize>| select(v).prop_map(|i| (VARIABLES[i].vr, Some(i)));
    let n = all.len() as u32;
    prop_oneof![
        6 => known(all),
        4 => known(inputs),
        1 => prop_oneof![Just(n), Just(999), Just(u32::MAX), any::<u32>()].prop_map(move |vr| (vr, index(ty, vr))),
    ]
}

fn real_value(i: Option<usize>) -> BoxedStrategy<f64> {
    let odd = select(vec![
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e308,
        -1e308,
        f64::MAX,
        1e6,
        1.5,
        -1.0,
        0.0,
        -0.0,
        5e-324,
    ]);
    let Some(i) = i else { return prop_oneof![odd, any::<f64>()].boxed() };
    let info = &VARIABLES[i];
    let (lo, hi) = (info.min.unwrap_or(-1e4), info.max.unwrap_or(1e4));
    let start = start_value(&ev_propulsion::fmu::start_values(), i).unwrap_or(0.0);
    prop_oneof![
        6 => (0.0..=1.0f64).prop_map(move |u| lo + u * (hi - lo)),
        3 => Just(start),
        1 => Just(lo),
        1 => Just(hi),
        1 => Just(hi + 1.0 + hi.abs()),
        1 => Just(lo - 1.0 - lo.abs()),
        2 => odd,
        1 => any::<f64>(),
    ]
    .boxed()
}

fn int_value(i: Option<usize>) -> BoxedStrategy<i32> {
    let odd = select(vec![i32::MIN, i32::MAX, -1, 0, 4, 7, 1002]);
    let Some(i) = i else { return prop_oneof![odd, any::<i32>()].boxed() };
    let info = &VARIABLES[i];
    let (lo, hi) = (info.min.unwrap_or(-10.0) as i32, info.max.unwrap_or(10.0) as i32);
    let start = start_value(&ev_propulsion::fmu::start_values(), i).unwrap_or(0.0) as i32;
    prop_oneof![6 => lo..=hi, 2 => Just(start), 1 => Just(lo - 1), 1 => Just(hi + 1), 1 => odd, 1 => any::<i32>()]
        .boxed()
}

fn pairs<T: std::fmt::Debug + 'static>(
    ty: VarType,
    value: impl Fn(Option<usize>) -> BoxedStrategy<T> + Clone + 'static,
) -> impl Strategy<Value = Vec<(u32, T)>> {
    let pair = vr_strategy(ty).prop_flat_map(move |(vr, i)| (Just(vr), value(i))).boxed();
    prop_oneof![12 => vec(pair.clone(), 0..6), 1 => vec(pair, 60..200)]
}

fn ptrs() -> impl Strategy<Value = Ptrs> {
    prop_oneof![20 => Just(Ptrs::Valid), 1 => Just(Ptrs::NullVr), 1 => Just(Ptrs::NullValue), 1 => Just(Ptrs::ZeroNull)]
}

fn get_strategy() -> impl Strategy<Value = Op> {
    let ty =
        select(vec![VarType::Real, VarType::Real, VarType::Real, VarType::Integer, VarType::Boolean, VarType::String]);
    (ty, ptrs()).prop_flat_map(|(ty, p)| {
        let all: Vec<u32> = indices(ty).iter().map(|&i| VARIABLES[i].vr).collect();
        let vrs = prop_oneof![
            8 => vec(vr_strategy(ty).prop_map(|(vr, _)| vr), 0..8),
            2 => Just(all),
            1 => vec(vr_strategy(ty).prop_map(|(vr, _)| vr), 60..300),
        ];
        vrs.prop_map(move |vrs| Op::Get { ty, vrs, ptrs: p })
    })
}

fn str_strategy() -> impl Strategy<Value = Str> {
    let shipped: Vec<&'static str> = SHIPPED_FILES.iter().map(|(n, _)| *n).collect();
    prop_oneof![
        6 => select(shipped.clone()).prop_map(Str::Shipped),
        1 => select(shipped).prop_map(Str::RepoAbs),
        3 => select(vec!["nope.toml", "../params/rwd.toml", "sub/rwd.toml", "", "/nonexistent/x.toml", "/tmp", "rwd.toml\\"])
            .prop_map(Str::Bad),
        1 => Just(Str::NotParams),
        1 => Just(Str::NotUtf8),
        1 => Just(Str::Long),
        1 => Just(Str::Null),
    ]
}

fn inst_strategy() -> impl Strategy<Value = Inst> {
    let name = prop_oneof![8 => Just(Name::Plain), 1 => Just(Name::Null), 1 => Just(Name::Empty), 1 => Just(Name::Long), 1 => Just(Name::NotUtf8)];
    let ty = prop_oneof![12 => Just(FMI2_CO_SIMULATION), 1 => Just(FMI2_MODEL_EXCHANGE), 1 => Just(2u32), 1 => Just(u32::MAX)];
    let guid = prop_oneof![12 => Just(Guid::Right), 1 => Just(Guid::Null), 1 => Just(Guid::Empty), 1 => Just(Guid::Other), 1 => Just(Guid::NoBraces)];
    let res = prop_oneof![
        3 => Just(Res::Null),
        4 => Just(Res::Repo),
        1 => Just(Res::RepoEncoded),
        1 => Just(Res::Http),
        1 => Just(Res::Garbage),
        1 => Just(Res::Missing)
    ];
    let funcs = prop_oneof![14 => Just(Funcs::Full), 1 => Just(Funcs::NoLogger), 1 => Just(Funcs::NoMemory), 1 => Just(Funcs::Null)];
    let flag = prop_oneof![4 => Just(0), 4 => Just(1), 1 => any::<i32>()];
    (name, ty, guid, res, funcs, flag.clone(), flag).prop_map(
        |(name, fmu_type, guid, res, funcs, visible, logging_on)| Inst {
            name,
            fmu_type,
            guid,
            res,
            funcs,
            visible,
            logging_on,
        },
    )
}

fn step_size() -> impl Strategy<Value = f64> {
    prop_oneof![
        12 => select(vec![1e-4, 1e-3, 1e-3, 1e-3, 2.5e-3, 0.01, 0.0123, 0.05, 0.2, 1.0]),
        1 => 1e-6..0.1f64,
        2 => select(vec![0.0, -0.0, -1e-3, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MIN, 1e-300, 5e-324]),
        1 => select(vec![HUGE_STEP, 1e300, f64::MAX]),
    ]
}

fn time_arg() -> impl Strategy<Value = Time> {
    prop_oneof![
        12 => Just(Time::Now),
        1 => select(vec![5e-7, -5e-7, 1e-9]).prop_map(Time::Off),
        2 => select(vec![2e-6, -2e-6, 1e-3, -1e-3, 1.0, -1.0, 1e6]).prop_map(Time::Off),
        1 => select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -1.0, 1e300]).prop_map(Time::Abs),
        1 => any::<f64>().prop_map(Time::Abs),
    ]
}

fn cat_strategy() -> impl Strategy<Value = Option<String>> {
    let known: Vec<String> = LOG_CATEGORIES.iter().map(|s| s.to_string()).collect();
    prop_oneof![
        8 => select(known).prop_map(Some),
        1 => select(vec!["logAll".to_owned(), "".to_owned(), "LOGCALLS".to_owned(), "logCalls ".to_owned()]).prop_map(Some),
        1 => Just(None),
    ]
}

fn op_strategy() -> impl Strategy<Value = Op> {
    let setup = (
        any::<bool>(),
        prop_oneof![Just(1e-6), Just(f64::NAN), Just(-1.0)],
        prop_oneof![
            8 => select(vec![0.0, 0.0, 2.5, -10.0, 1234.5, 1e6]),
            1 => select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300]),
        ],
        any::<bool>(),
        prop_oneof![select(vec![10.0, 1e9, 0.0, -20.0, f64::NAN, f64::INFINITY])],
    )
        .prop_map(|(tol_defined, tol, start, stop_defined, stop)| Op::Setup {
            tol_defined,
            tol,
            start,
            stop_defined,
            stop,
        });
    let lifecycle = prop_oneof![
        3 => setup,
        4 => Just(Op::EnterInit),
        4 => Just(Op::ExitInit),
        1 => Just(Op::Terminate),
        1 => Just(Op::Reset),
    ];
    let sets = prop_oneof![
        8 => (pairs(VarType::Real, real_value), ptrs()).prop_map(|(vals, ptrs)| Op::SetReal { vals, ptrs }),
        2 => (pairs(VarType::Integer, int_value), ptrs()).prop_map(|(vals, ptrs)| Op::SetInteger { vals, ptrs }),
        2 => (pairs(VarType::Boolean, |_| prop_oneof![4 => 0..=1i32, 1 => any::<i32>()].boxed()), ptrs())
            .prop_map(|(vals, ptrs)| Op::SetBoolean { vals, ptrs }),
        1 => (vec((prop_oneof![8 => Just(0u32), 1 => Just(1u32), 1 => any::<u32>()], str_strategy()), 0..3), ptrs())
            .prop_map(|(vals, ptrs)| Op::SetString { vals, ptrs }),
    ];
    let step = (time_arg(), step_size(), prop_oneof![Just(0), Just(1), any::<i32>()])
        .prop_map(|(t, h, no_prior)| Op::DoStep { t, h, no_prior });
    let status = (
        0..5u8,
        prop_oneof![4 => 0..4u32, 1 => Just(4u32), 1 => Just(99u32), 1 => Just(u32::MAX)],
        prop::bool::weighted(0.1),
    )
        .prop_map(|(func, kind, null_value)| Op::Status { func, kind, null_value });
    let logging = (any::<bool>(), vec(cat_strategy(), 0..4), prop::bool::weighted(0.1))
        .prop_map(|(on, cats, null_array)| Op::SetDebugLogging { on, cats, null_array });
    let idx = prop_oneof![8 => any::<usize>().prop_map(Some), 1 => Just(None)];
    let state = prop_oneof![
        3 => (prop_oneof![3 => Just(None), 1 => any::<usize>().prop_map(Some)], prop::bool::weighted(0.1))
            .prop_map(|(reuse, null_out)| Op::GetState { reuse, null_out }),
        3 => idx.clone().prop_map(|k| Op::SetState { k }),
        2 => (idx.clone(), prop::bool::weighted(0.1)).prop_map(|(k, null_arg)| Op::FreeState { k, null_arg }),
        2 => (idx.clone(), prop::bool::weighted(0.1)).prop_map(|(k, null_out)| Op::StateSize { k, null_out }),
        2 => (
            idx,
            prop_oneof![
                6 => Just(Size::Exact),
                1 => any::<usize>().prop_map(|d| Size::Less(d % 1000)),
                1 => (0..64usize).prop_map(Size::More),
                1 => Just(Size::Zero),
                1 => Just(Size::NullBuffer)
            ]
        )
            .prop_map(|(k, size)| Op::Serialize { k, size }),
        3 => (
            prop_oneof![
                4 => any::<usize>().prop_map(Bytes::Exact),
                1 => (any::<usize>(), any::<usize>()).prop_map(|(j, n)| Bytes::Truncated(j, n)),
                2 => (any::<usize>(), any::<usize>(), any::<u8>()).prop_map(|(j, at, x)| Bytes::Flipped(j, at, x)),
                1 => (any::<usize>(), vec(any::<u8>(), 1..16)).prop_map(|(j, t)| Bytes::Extended(j, t)),
                1 => vec(any::<u8>(), 0..300).prop_map(Bytes::Random),
                1 => prop_oneof![Just(0usize), Just(16usize)].prop_map(Bytes::Null),
            ],
            prop::bool::weighted(0.1)
        )
            .prop_map(|(bytes, null_out)| Op::Deserialize { bytes, null_out }),
    ];
    let misc = prop_oneof![
        1 => Just(Op::CancelStep),
        2 => (0..3u8, 0..4usize, any::<bool>()).prop_map(|(func, n, null_arrays)| Op::Unsupported { func, n, null_arrays }),
        3 => inst_strategy().prop_map(Op::Instantiate),
        1 => Just(Op::FreeInstance),
        1 => Just(Op::FreeInstanceNull),
    ];
    let call = prop_oneof![
        12 => lifecycle,
        14 => sets,
        12 => get_strategy(),
        14 => step,
        3 => status,
        2 => logging,
        5 => state,
        3 => misc,
    ];
    prop_oneof![30 => call.clone(), 1 => call.prop_map(|op| Op::Null(Box::new(op)))]
}

fn seq_strategy(max_len: usize) -> impl Strategy<Value = Seq> {
    let first = prop_oneof![12 => Just(Inst {
        name: Name::Plain,
        fmu_type: FMI2_CO_SIMULATION,
        guid: Guid::Right,
        res: Res::Repo,
        funcs: Funcs::Full,
        visible: 0,
        logging_on: 0,
    }), 2 => inst_strategy()];
    // most sequences start initialized, so the stepping states are fuzzed as much as the others
    let init = vec![
        Op::Setup { tol_defined: false, tol: 0.0, start: 0.0, stop_defined: false, stop: 0.0 },
        Op::EnterInit,
        Op::ExitInit,
    ];
    let prefix = prop_oneof![3 => Just(vec![]), 7 => Just(init)];
    (first, prefix, vec(op_strategy(), 1..=max_len)).prop_map(|(first, mut ops, more)| {
        ops.extend(more);
        Seq { first, ops }
    })
}

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok().and_then(|s| s.parse().ok())
}

#[test]
fn random_call_sequences_follow_the_state_machine() {
    let cases = env_u64("FUZZ_CASES").unwrap_or(2000) as u32;
    let seed = env_u64("FUZZ_SEED").unwrap_or(7);
    let mut seed_bytes = [0u8; 32];
    seed_bytes[..8].copy_from_slice(&seed.to_le_bytes());
    let config = Config { cases, failure_persistence: None, max_shrink_iters: 20_000, ..Config::default() };
    let mut runner = TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &seed_bytes));
    let watch = Watch::start();
    let calls = std::cell::Cell::new(0usize);
    let stats = std::cell::RefCell::new(Stats::new());
    let t0 = Instant::now();
    let result = runner.run(&seq_strategy(60), |seq| {
        let mut r = Runner::new(watch.clone());
        let res = r.run(&seq);
        if !r.c.is_null() {
            r.free_live();
        }
        calls.set(calls.get() + r.calls);
        for (f, n) in &r.stats {
            let e = &mut stats.borrow_mut().entry(f).or_default().clone();
            let mut tot = *stats.borrow().get(f).unwrap_or(&[0; 6]);
            for k in 0..6 {
                tot[k] += n[k];
            }
            let _ = e;
            stats.borrow_mut().insert(f, tot);
        }
        res
    });
    eprintln!(
        "fuzz_calls: {cases} sequences (seed {seed}), {} FMI calls in {:.1} s",
        calls.get(),
        t0.elapsed().as_secs_f64()
    );
    eprintln!("{:<32} {:>9} {:>9} {:>9}", "function", "OK", "Warning", "Error");
    for (f, n) in stats.borrow().iter() {
        eprintln!("{f:<32} {:>9} {:>9} {:>9}", n[0], n[1], n[3]);
    }
    match result {
        Ok(()) => {}
        Err(TestError::Fail(why, seq)) => panic!("{why}\nminimal failing sequence:\n{seq:#?}"),
        Err(e) => panic!("{e}"),
    }
}
