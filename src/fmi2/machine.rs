//! The FMI 2.0 co-simulation state machine: the states and, per function, the states it may be
//! called in (FMI 2.0 standard, section 4.2.4; the masks follow the Reference FMUs).

/// FMI 2.0 co-simulation states (Reference-FMUs naming).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Instantiated = 1 << 1,
    InitializationMode = 1 << 2,
    StepComplete = 1 << 5,
    StepInProgress = 1 << 6,
    StepFailed = 1 << 7,
    StepCanceled = 1 << 8,
    Terminated = 1 << 9,
    Error = 1 << 10,
    Fatal = 1 << 11,
}

/// Allowed states per function (FMI 2.0 standard, section 4.2.4; as Reference-FMUs' masks).
pub mod mask {
    use super::State::*;
    const fn m(s: &[super::State]) -> u32 {
        let mut r = 0;
        let mut i = 0;
        while i < s.len() {
            r |= s[i] as u32;
            i += 1;
        }
        r
    }
    pub const SET_DEBUG_LOGGING: u32 = m(&[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepInProgress,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ]);
    pub const SETUP_EXPERIMENT: u32 = m(&[Instantiated]);
    pub const ENTER_INITIALIZATION_MODE: u32 = m(&[Instantiated]);
    pub const EXIT_INITIALIZATION_MODE: u32 = m(&[InitializationMode]);
    pub const TERMINATE: u32 = m(&[StepComplete, StepFailed]);
    pub const RESET: u32 =
        m(&[Instantiated, InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    pub const GET: u32 = m(&[InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    pub const SET: u32 = m(&[Instantiated, InitializationMode, StepComplete]);
    pub const FMU_STATE: u32 =
        m(&[Instantiated, InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    pub const DIRECTIONAL_DERIVATIVE: u32 =
        m(&[InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    pub const SET_REAL_INPUT_DERIVATIVES: u32 = m(&[Instantiated, InitializationMode, StepComplete]);
    pub const GET_REAL_OUTPUT_DERIVATIVES: u32 = m(&[StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    pub const DO_STEP: u32 = m(&[StepComplete]);
    pub const CANCEL_STEP: u32 = m(&[StepInProgress]);
    pub const GET_STATUS: u32 = m(&[StepComplete, StepInProgress, StepFailed, Terminated]);
}
