//! Links the board image with cortex-m-rt's and defmt's linker scripts; only when building for
//! the MCU (`target_os = "none"`), so host builds and tests never see them.
use std::{env, fs, path::PathBuf};

fn main() {
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
    if env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("none") {
        return;
    }
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap_or_default());
    let memory = fs::read("memory.x").unwrap_or_default();
    if fs::write(out.join("memory.x"), memory).is_err() {
        println!("cargo:warning=could not copy memory.x to OUT_DIR");
    }
    // Only the board binary gets the search path and scripts: a link-search would propagate
    // to every crate linking the library (hil-tests' QEMU image has its own memory.x).
    println!("cargo:rustc-link-arg-bin=board=-L{}", out.display());
    println!("cargo:rustc-link-arg-bin=board=-Tlink.x");
    println!("cargo:rustc-link-arg-bin=board=-Tdefmt.x");
    println!("cargo:rustc-link-arg-bin=board=--nmagic");
}
