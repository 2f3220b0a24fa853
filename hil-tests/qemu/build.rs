//! Links the MCU build with cortex-m-rt's `link.x` and the mps2-an386 `memory.x`, so that
//! `cargo build -p hil-tests-qemu --target thumbv7em-none-eabihf` needs no `.cargo/config.toml`.
//! The host build links as any host program.

use std::{env, fs, path::PathBuf};

fn main() {
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
    if env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("none") {
        return;
    }
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x to OUT_DIR");
    // This directory first, so this memory.x wins over any a dependency puts on the path.
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rustc-link-arg-bins=-Tlink.x");
    println!("cargo:rustc-link-arg-bins=--nmagic");
}
