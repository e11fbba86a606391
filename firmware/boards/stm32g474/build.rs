//! Puts `memory.x` on the linker's search path and tells the image which controller
//! parameters to compile in (`MAGLEV_BOARD_PARAMS`, a `ControllerParams` literal as
//! `mcu_vectors` writes it; default `../../../tests/vectors/k4_params.rs`).
use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    if let Err(e) = std::fs::copy(manifest.join("memory.x"), out.join("memory.x")) {
        panic!("maglev-board build: cannot copy memory.x into OUT_DIR: {e}");
    }
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=MAGLEV_BOARD_PARAMS");
    let params = match std::env::var_os("MAGLEV_BOARD_PARAMS") {
        Some(p) => PathBuf::from(p),
        None => manifest.join("../../../tests/vectors/k4_params.rs"),
    };
    let params = params.canonicalize().unwrap_or(params);
    if !params.is_file() {
        panic!(
            "maglev-board build: controller parameters `{}` missing (README.md, \"Controller parameters\")",
            params.display()
        );
    }
    println!("cargo:rerun-if-changed={}", params.display());
    println!(
        "cargo:rustc-env=MAGLEV_BOARD_PARAMS_FILE={}",
        params.display()
    );
}
