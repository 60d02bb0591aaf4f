//! Sets `cfg(ratbrdf_avx512)` when the compiler has the AVX-512 intrinsics
//! (stable since Rust 1.89): the crate's MSRV stays 1.82, where the batch
//! evaluator takes its AVX or SSE2 lanes only.

fn main() {
    println!("cargo:rustc-check-cfg=cfg(ratbrdf_avx512)");
    println!("cargo:rerun-if-changed=build.rs");
    if autocfg::new().probe_rustc_version(1, 89) {
        println!("cargo:rustc-cfg=ratbrdf_avx512");
    }
}
