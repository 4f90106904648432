//! The logger: messages through the host's callback, formatted into a fixed buffer (no
//! allocation), per category switched by fmi2SetDebugLogging. The categories are the generated
//! ones (`crate::fmu::generated::LogCategory`, from build.rs, which also declares them in
//! modelDescription.xml).

use std::ffi::{CStr, CString};
use std::fmt::Write as _;

use super::types::*;
use crate::fmu::generated::{LogCategory, LOG_CATEGORIES, LOG_CATEGORIES_C};

/// Longest message in bytes (longer ones are cut).
const BUF: usize = 2048;

/// The instance's logger.
pub struct Logger {
    name: CString,
    callbacks: Fmi2CallbackFunctions,
    /// per category of LOG_CATEGORIES
    on: [bool; LOG_CATEGORIES.len()],
    /// message buffer: logging allocates nothing
    buf: [u8; BUF],
}

/// Writes into a byte buffer, keeping room for the NUL and dropping interior NULs.
struct BufWriter<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl std::fmt::Write for BufWriter<'_> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        for &b in s.as_bytes() {
            if self.len + 1 < self.buf.len() && b != 0 {
                self.buf[self.len] = b;
                self.len += 1;
            }
        }
        Ok(())
    }
}

impl Logger {
    /// Warnings, errors and fatal errors are on; the debug categories follow `logging_on`.
    pub fn new(name: &CStr, callbacks: Fmi2CallbackFunctions, logging_on: bool) -> Self {
        let mut on = [logging_on; LOG_CATEGORIES.len()];
        for c in [LogCategory::StatusWarning, LogCategory::StatusError, LogCategory::StatusFatal] {
            on[c as usize] = true;
        }
        Logger { name: name.to_owned(), callbacks, on, buf: [0; BUF] }
    }

    /// Whether messages of `cat` are passed on (errors and fatal errors always are).
    pub fn is_on(&self, cat: LogCategory) -> bool {
        self.on[cat as usize] || matches!(cat, LogCategory::StatusError | LogCategory::StatusFatal)
    }

    /// Logs through the host's logger as `logger(env, name, status, category, "%s", msg)`.
    /// Formats into a fixed buffer: no allocation.
    pub fn log(&mut self, status: Fmi2Status, cat: LogCategory, args: std::fmt::Arguments) {
        let Some(logger) = self.callbacks.logger else { return };
        if !self.is_on(cat) {
            return;
        }
        let mut w = BufWriter { buf: &mut self.buf, len: 0 };
        let _ = w.write_fmt(args);
        let len = w.len;
        self.buf[len] = 0;
        // SAFETY: the logger comes from the host's callback struct, which FMI requires to stay
        // valid for the instance's lifetime; every string passed is NUL-terminated and outlives
        // the call.
        unsafe {
            logger(
                self.callbacks.component_environment,
                self.name.as_ptr(),
                status,
                LOG_CATEGORIES_C[cat as usize].as_ptr(),
                c"%s".as_ptr(),
                self.buf.as_ptr() as *const std::ffi::c_char,
            );
        }
    }

    /// fmi2SetDebugLogging: `categories` empty = all. A call naming an unknown category changes
    /// nothing and returns the message.
    pub fn set(&mut self, on: bool, categories: &[&CStr]) -> Result<(), String> {
        if categories.is_empty() {
            self.on = [on; LOG_CATEGORIES.len()];
            return Ok(());
        }
        let mut next = self.on;
        for c in categories {
            match LOG_CATEGORIES.iter().position(|n| n.as_bytes() == c.to_bytes()) {
                Some(i) => next[i] = on,
                None => {
                    return Err(format!(
                        "fmi2SetDebugLogging: unknown log category \"{}\" (known: {})",
                        c.to_string_lossy(),
                        LOG_CATEGORIES.join(", ")
                    ))
                }
            }
        }
        self.on = next;
        Ok(())
    }
}
