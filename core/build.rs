//! Tells the int8 kernels whether the target has the Arm DSP instructions
//! (`SXTB16`, `SMLAD`): stable Rust cannot test `target_feature = "dsp"`, so
//! the target name decides (Cortex-M4/M7 are `thumbv7em-*`).

fn main() {
    println!("cargo::rustc-check-cfg=cfg(corral_arm_dsp)");
    println!("cargo::rerun-if-changed=build.rs");
    let target = std::env::var("TARGET").unwrap_or_default();
    if target.starts_with("thumbv7em-") {
        println!("cargo::rustc-cfg=corral_arm_dsp");
    }
}
