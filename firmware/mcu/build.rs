//! Puts `memory.x` on the linker's search path (cortex-m-rt's `link.x` includes it) and tells the
//! image where its test vectors are (`MAGLEV_MCU_VECTORS`, default `../../tests/vectors`).
use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    if let Err(e) = std::fs::copy(manifest.join("memory.x"), out.join("memory.x")) {
        panic!("maglev-mcu build: cannot copy memory.x into OUT_DIR: {e}");
    }
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");

    println!("cargo:rerun-if-env-changed=MAGLEV_MCU_VECTORS");
    let dir = match std::env::var_os("MAGLEV_MCU_VECTORS") {
        Some(d) => PathBuf::from(d),
        None => manifest.join("../../tests/vectors"),
    };
    let dir = dir.canonicalize().unwrap_or(dir);
    for k in [2, 4, 8] {
        for name in [format!("k{k}.bin"), format!("k{k}_params.rs")] {
            let f = dir.join(&name);
            if !f.is_file() {
                panic!(
                    "maglev-mcu build: test vector `{}` missing; generate it with \
                     `cargo run -p maglev-tests --bin mcu_vectors -- --out {}`",
                    f.display(),
                    dir.display()
                );
            }
            println!("cargo:rerun-if-changed={}", f.display());
        }
    }
    println!("cargo:rustc-env=MAGLEV_MCU_VECTORS_DIR={}", dir.display());
}
