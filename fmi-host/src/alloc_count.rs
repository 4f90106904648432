//! The allocation counter of every host here: heap allocations and frees seen at the C malloc
//! family, counted on the threads that asked for it, or in the whole process.
//!
//! Where the events come from: [`interpose_malloc!`](crate::interpose_malloc) defines `malloc`,
//! `free`, `calloc`, `realloc` and the aligned variants in the binary that invokes it; they count
//! here and forward to glibc's `__libc_*` entry points. In a binary that links the FMU, every Rust
//! allocation (the global allocator is the system one) reaches them by static linking. A binary
//! that dlopens the FMU also exports them (`-Wl,--export-dynamic-symbol=malloc`, …; bench/build.rs):
//! the FMU's own `malloc` references bind to the executable's definitions, which come first in the
//! global lookup scope (ELF interposition, the way glibc documents replacing malloc). No
//! LD_PRELOAD, no deprecated `__malloc_hook`. The invoking binary must not run under valgrind,
//! which replaces the malloc family itself.
//!
//! Scopes: [`Scope::Thread`] counts only what the calling thread allocates while the counter
//! lives. A test harness needs that: libtest's main thread does its own bookkeeping (allocating)
//! right after it starts a test thread, and on a loaded machine that overlapped a counted loop.
//! [`Scope::Process`] counts every thread, for a single-threaded timed loop in which anything
//! another thread of the FMU allocated would count too.
//!
//! Check that the hook is in place before trusting a zero: [`Counter::counts`] must move when the
//! thread allocates (a `Box`), and in a dlopening host when the FMU allocates (fmi2Instantiate).

use std::cell::Cell;
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering::Relaxed};

/// Which allocations a [`Counter`] counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    /// only the calling thread's
    Thread,
    /// every thread's
    Process,
}

static PROCESS_COUNTERS: AtomicUsize = AtomicUsize::new(0);
static PROCESS_ALLOCS: AtomicU64 = AtomicU64::new(0);
static PROCESS_FREES: AtomicU64 = AtomicU64::new(0);

// const-initialized, no destructor: native TLS of the executable, nothing allocated on access
// (this is read inside malloc).
thread_local! {
    static THREAD_COUNTERS: Cell<usize> = const { Cell::new(0) };
    static THREAD_ALLOCS: Cell<u64> = const { Cell::new(0) };
    static THREAD_FREES: Cell<u64> = const { Cell::new(0) };
}

fn bump_thread(c: &'static std::thread::LocalKey<Cell<u64>>) {
    // try_with: false during thread teardown, when the thread-locals are gone
    if THREAD_COUNTERS.try_with(Cell::get).unwrap_or(0) > 0 {
        let _ = c.try_with(|x| x.set(x.get() + 1));
    }
}

/// An allocation (malloc, calloc, realloc, an aligned allocation): called by the interposed
/// functions.
#[doc(hidden)]
#[inline]
pub fn on_alloc() {
    if PROCESS_COUNTERS.load(Relaxed) > 0 {
        PROCESS_ALLOCS.fetch_add(1, Relaxed);
    }
    bump_thread(&THREAD_ALLOCS);
}

/// A free of a non-NULL pointer.
#[doc(hidden)]
#[inline]
pub fn on_free() {
    if PROCESS_COUNTERS.load(Relaxed) > 0 {
        PROCESS_FREES.fetch_add(1, Relaxed);
    }
    bump_thread(&THREAD_FREES);
}

/// Counts allocations and frees in its scope from [`Counter::start`] until dropped. A thread
/// counter is read on its thread (it is not `Send`).
pub struct Counter {
    scope: Scope,
    allocs0: u64,
    frees0: u64,
    _not_send: PhantomData<*const ()>,
}

impl Counter {
    pub fn start(scope: Scope) -> Counter {
        let (allocs0, frees0) = match scope {
            Scope::Thread => {
                THREAD_COUNTERS.with(|c| c.set(c.get() + 1));
                (THREAD_ALLOCS.with(Cell::get), THREAD_FREES.with(Cell::get))
            }
            Scope::Process => {
                PROCESS_COUNTERS.fetch_add(1, Relaxed);
                (PROCESS_ALLOCS.load(Relaxed), PROCESS_FREES.load(Relaxed))
            }
        };
        Counter { scope, allocs0, frees0, _not_send: PhantomData }
    }

    /// (allocations, frees) since the start; realloc counts as one allocation.
    pub fn counts(&self) -> (u64, u64) {
        let (a, f) = match self.scope {
            Scope::Thread => (THREAD_ALLOCS.with(Cell::get), THREAD_FREES.with(Cell::get)),
            Scope::Process => (PROCESS_ALLOCS.load(Relaxed), PROCESS_FREES.load(Relaxed)),
        };
        (a - self.allocs0, f - self.frees0)
    }
}

impl Drop for Counter {
    fn drop(&mut self) {
        match self.scope {
            Scope::Thread => {
                let _ = THREAD_COUNTERS.try_with(|c| c.set(c.get() - 1));
            }
            Scope::Process => {
                PROCESS_COUNTERS.fetch_sub(1, Relaxed);
            }
        }
    }
}

/// glibc's own entry points, for the interposed functions to forward to.
#[doc(hidden)]
pub mod glibc {
    use std::ffi::c_void;
    extern "C" {
        pub fn __libc_malloc(n: usize) -> *mut c_void;
        pub fn __libc_free(p: *mut c_void);
        pub fn __libc_calloc(n: usize, size: usize) -> *mut c_void;
        pub fn __libc_realloc(p: *mut c_void, n: usize) -> *mut c_void;
        pub fn __libc_memalign(align: usize, n: usize) -> *mut c_void;
        pub fn __libc_valloc(n: usize) -> *mut c_void;
        pub fn __libc_pvalloc(n: usize) -> *mut c_void;
    }
    pub const EINVAL: i32 = 22;
    pub const ENOMEM: i32 = 12;
}

/// Defines the C malloc family in the invoking binary (Linux, glibc), counting into
/// [`crate::alloc_count`]; see the module documentation. Invoke it once, at the top level of a
/// binary's root module (an integration test's file, a bench's main.rs).
#[macro_export]
macro_rules! interpose_malloc {
    () => {
        const _: () = {
            use std::ffi::c_void;
            use $crate::alloc_count::{glibc, on_alloc, on_free};

            #[no_mangle]
            pub unsafe extern "C" fn malloc(n: usize) -> *mut c_void {
                on_alloc();
                // SAFETY: forwards the caller's contract to glibc.
                unsafe { glibc::__libc_malloc(n) }
            }

            #[no_mangle]
            pub unsafe extern "C" fn free(p: *mut c_void) {
                if !p.is_null() {
                    on_free();
                }
                // SAFETY: as malloc.
                unsafe { glibc::__libc_free(p) }
            }

            #[no_mangle]
            pub unsafe extern "C" fn calloc(n: usize, size: usize) -> *mut c_void {
                on_alloc();
                // SAFETY: as malloc.
                unsafe { glibc::__libc_calloc(n, size) }
            }

            #[no_mangle]
            pub unsafe extern "C" fn realloc(p: *mut c_void, n: usize) -> *mut c_void {
                on_alloc();
                // SAFETY: as malloc.
                unsafe { glibc::__libc_realloc(p, n) }
            }

            #[no_mangle]
            pub unsafe extern "C" fn memalign(align: usize, n: usize) -> *mut c_void {
                on_alloc();
                // SAFETY: as malloc.
                unsafe { glibc::__libc_memalign(align, n) }
            }

            #[no_mangle]
            pub unsafe extern "C" fn aligned_alloc(align: usize, n: usize) -> *mut c_void {
                on_alloc();
                // SAFETY: as malloc (glibc's aligned_alloc is memalign).
                unsafe { glibc::__libc_memalign(align, n) }
            }

            #[no_mangle]
            pub unsafe extern "C" fn posix_memalign(out: *mut *mut c_void, align: usize, n: usize) -> i32 {
                if !align.is_power_of_two() || align < std::mem::size_of::<usize>() {
                    return glibc::EINVAL;
                }
                on_alloc();
                // SAFETY: as malloc; `out` is the caller's valid pointer.
                unsafe {
                    let p = glibc::__libc_memalign(align, n);
                    if p.is_null() {
                        return glibc::ENOMEM;
                    }
                    *out = p;
                }
                0
            }

            #[no_mangle]
            pub unsafe extern "C" fn valloc(n: usize) -> *mut c_void {
                on_alloc();
                // SAFETY: as malloc.
                unsafe { glibc::__libc_valloc(n) }
            }

            #[no_mangle]
            pub unsafe extern "C" fn pvalloc(n: usize) -> *mut c_void {
                on_alloc();
                // SAFETY: as malloc.
                unsafe { glibc::__libc_pvalloc(n) }
            }
        };
    };
}
