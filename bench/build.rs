//! Exports the bench binary's malloc family (defined by `fmi_host::interpose_malloc!()` in
//! src/main.rs; fmi-host/src/alloc_count.rs) to the dynamic symbol table, so the dlopened FMU's
//! calls to malloc/free bind to them (ELF symbol interposition: the executable comes first in the
//! global lookup scope). No LD_PRELOAD.
fn main() {
    for s in ["malloc", "free", "calloc", "realloc", "memalign", "aligned_alloc", "posix_memalign", "valloc", "pvalloc"]
    {
        println!("cargo:rustc-link-arg-bins=-Wl,--export-dynamic-symbol={s}");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
