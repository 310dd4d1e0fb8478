//! Puts memory.x on the linker's path and picks the embedded actor:
//! `CORRAL_ACTOR` (a path, relative to this crate or absolute) or the
//! committed int8 3v1 actor.

use std::path::PathBuf;

fn main() {
    let here = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("set by cargo"));
    std::fs::copy(here.join("memory.x"), out.join("memory.x")).expect("copying memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=CORRAL_ACTOR");
    let actor = std::env::var_os("CORRAL_ACTOR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("actors/3v1-greedy-int8.crla"));
    let actor = here.join(actor);
    assert!(
        actor.is_file(),
        "CORRAL_ACTOR: no file at {}",
        actor.display()
    );
    println!("cargo:rerun-if-changed={}", actor.display());
    println!("cargo:rustc-env=CORRAL_ACTOR_PATH={}", actor.display());
}
