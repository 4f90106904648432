//! The watchdog: a hang cannot be turned into a test failure, so a thread ends the process,
//! naming the call, when one takes longer than [`CALL_LIMIT`].

use std::io::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A single call taking longer than this is a hang.
pub const CALL_LIMIT: Duration = Duration::from_secs(30);

/// The call in progress; a thread ends the process if one takes longer than CALL_LIMIT (a hang
/// cannot be turned into a test failure otherwise).
pub struct Watch {
    pub busy: Mutex<Option<(Instant, &'static str, f64)>>,
    pub done: AtomicBool,
}

impl Watch {
    pub fn start() -> Arc<Watch> {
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
    pub fn begin(&self, func: &'static str, x: f64) {
        *self.busy.lock().unwrap() = Some((Instant::now(), func, x));
    }
    pub fn end(&self) {
        *self.busy.lock().unwrap() = None;
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
    }
}
