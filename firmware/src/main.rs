//! A pursuer team on a Cortex-M board: the actor in the board's flash
//! partition flies every pursuer through whole games of the core while the
//! evaders follow the build's strategy. Logs each pursuer's command per step
//! as the bits of its two f32s (so the host can compare exactly) and each
//! episode's outcome (see `log`). A partition without a usable actor is
//! reported by name and greedy pursuit flies instead.
//!
//! The board (`stm32f405`, `nrf51822`, `mps2-an386`), the game
//! (`CORRAL_SCENARIO`), the number type (`fixed`) and the log (`qemu` or
//! `rtt`) are chosen at build time; the actor is not, so a new actor is
//! flashed without rebuilding (`corral export --partition BOARD`).
//!
//! With the `measure` feature it times actor inference and game steps with
//! SysTick instead; under QEMU's `-icount shift=0` those are instruction
//! counts (see `firmware/measure`).
#![no_std]
#![no_main]

mod boot;
mod config;
mod log;
#[cfg(feature = "measure")]
mod measure;
mod play;

use cortex_m_rt::entry;
use play::Pilot;

/// Seeds of the episodes played.
#[cfg(not(feature = "measure"))]
const SEEDS: core::ops::Range<u64> = 0..3;

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    log::error("panic", "the firmware panicked");
    log::finish(false)
}

#[entry]
fn main() -> ! {
    #[cfg(feature = "measure")]
    measure::paint_stack();
    let (recorded, scenario) = match config::scenario() {
        Ok(s) => s,
        Err(e) => {
            log::error("the build's scenario", &e);
            log::finish(false)
        }
    };
    let pilot = boot::actor(&recorded).map_or(Pilot::Greedy, Pilot::Actor);
    #[cfg(feature = "measure")]
    measure::run(&pilot, &scenario);
    #[cfg(not(feature = "measure"))]
    let ok = SEEDS.fold(true, |ok, seed| {
        play::episode(&pilot, &scenario, seed) && ok
    });
    #[cfg(feature = "measure")]
    let ok = true;
    log::finish(ok)
}
