//! Counts every heap allocation and free in the process, the dlopened FMU's included.
//!
//! The FMU is a Rust cdylib whose global allocator is the system one, i.e. glibc's `malloc`, so a
//! `#[global_allocator]` in this binary cannot see its allocations. Instead this binary defines
//! the C malloc family itself and exports it (build.rs: `--export-dynamic-symbol`): the FMU's
//! `malloc` references then bind to these functions (ELF interposition, the executable comes first
//! in the lookup scope; glibc documents replacing malloc this way), which count and forward to
//! glibc's `__libc_*` entry points. No LD_PRELOAD, no deprecated `__malloc_hook`. The bench checks
//! that the count moves when the FMU allocates (fmi2Instantiate), so a zero in the loop means
//! "nothing allocated", not "nothing seen".

use std::ffi::c_void;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

static ALLOCS: AtomicU64 = AtomicU64::new(0);
static FREES: AtomicU64 = AtomicU64::new(0);

extern "C" {
    fn __libc_malloc(n: usize) -> *mut c_void;
    fn __libc_free(p: *mut c_void);
    fn __libc_calloc(n: usize, size: usize) -> *mut c_void;
    fn __libc_realloc(p: *mut c_void, n: usize) -> *mut c_void;
    fn __libc_memalign(align: usize, n: usize) -> *mut c_void;
    fn __libc_valloc(n: usize) -> *mut c_void;
    fn __libc_pvalloc(n: usize) -> *mut c_void;
}

/// (allocations, frees) since the process started; realloc counts as one allocation.
pub fn counts() -> (u64, u64) {
    (ALLOCS.load(Relaxed), FREES.load(Relaxed))
}

/// Bytes in use by malloc (glibc `mallinfo2().uordblks`): a second, independent view.
pub fn in_use_bytes() -> usize {
    // SAFETY: mallinfo2 only reads the allocator's statistics.
    unsafe { libc::mallinfo2() }.uordblks
}

#[no_mangle]
pub unsafe extern "C" fn malloc(n: usize) -> *mut c_void {
    ALLOCS.fetch_add(1, Relaxed);
    // SAFETY: forwards the caller's contract to glibc.
    unsafe { __libc_malloc(n) }
}

#[no_mangle]
pub unsafe extern "C" fn free(p: *mut c_void) {
    if !p.is_null() {
        FREES.fetch_add(1, Relaxed);
    }
    // SAFETY: as malloc.
    unsafe { __libc_free(p) }
}

#[no_mangle]
pub unsafe extern "C" fn calloc(n: usize, size: usize) -> *mut c_void {
    ALLOCS.fetch_add(1, Relaxed);
    // SAFETY: as malloc.
    unsafe { __libc_calloc(n, size) }
}

#[no_mangle]
pub unsafe extern "C" fn realloc(p: *mut c_void, n: usize) -> *mut c_void {
    ALLOCS.fetch_add(1, Relaxed);
    // SAFETY: as malloc.
    unsafe { __libc_realloc(p, n) }
}

#[no_mangle]
pub unsafe extern "C" fn memalign(align: usize, n: usize) -> *mut c_void {
    ALLOCS.fetch_add(1, Relaxed);
    // SAFETY: as malloc.
    unsafe { __libc_memalign(align, n) }
}

#[no_mangle]
pub unsafe extern "C" fn aligned_alloc(align: usize, n: usize) -> *mut c_void {
    ALLOCS.fetch_add(1, Relaxed);
    // SAFETY: as malloc (glibc's aligned_alloc is memalign).
    unsafe { __libc_memalign(align, n) }
}

#[no_mangle]
pub unsafe extern "C" fn posix_memalign(out: *mut *mut c_void, align: usize, n: usize) -> libc::c_int {
    if !align.is_power_of_two() || align < std::mem::size_of::<usize>() {
        return libc::EINVAL;
    }
    ALLOCS.fetch_add(1, Relaxed);
    // SAFETY: as malloc; `out` is the caller's valid pointer.
    unsafe {
        let p = __libc_memalign(align, n);
        if p.is_null() {
            return libc::ENOMEM;
        }
        *out = p;
    }
    0
}

#[no_mangle]
pub unsafe extern "C" fn valloc(n: usize) -> *mut c_void {
    ALLOCS.fetch_add(1, Relaxed);
    // SAFETY: as malloc.
    unsafe { __libc_valloc(n) }
}

#[no_mangle]
pub unsafe extern "C" fn pvalloc(n: usize) -> *mut c_void {
    ALLOCS.fetch_add(1, Relaxed);
    // SAFETY: as malloc.
    unsafe { __libc_pvalloc(n) }
}
