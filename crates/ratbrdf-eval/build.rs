//! Sets `cfg(ratbrdf_avx512)` when the compiler has the AVX-512 intrinsics
//! (stable since Rust 1.89): the crate's MSRV stays 1.82, where the batch
//! evaluator takes its AVX or SSE2 lanes only.

use std::process::Command;

fn main() {
    println!("cargo:rustc-check-cfg=cfg(ratbrdf_avx512)");
    println!("cargo:rerun-if-changed=build.rs");
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let minor =
        Command::new(rustc).arg("--version").output().ok().and_then(|o| String::from_utf8(o.stdout).ok()).and_then(
            |v| v.split_whitespace().nth(1).and_then(|n| n.split('.').nth(1)).and_then(|m| m.parse::<u32>().ok()),
        );
    if minor.is_some_and(|m| m >= 89) {
        println!("cargo:rustc-cfg=ratbrdf_avx512");
    }
}
