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

unsafe extern "C" {
    /// cortex-m-rt's handler for exceptions and interrupts nobody binds.
    fn DefaultHandler();
}

/// The chip's device interrupt vectors, none of them used: cortex-m-rt
/// would otherwise reserve room for 240.
#[unsafe(link_section = ".vector_table.interrupts")]
#[unsafe(no_mangle)]
static __INTERRUPTS: [unsafe extern "C" fn(); config::INTERRUPTS] =
    [DefaultHandler; config::INTERRUPTS];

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
    {
        measure::run(&pilot, &scenario);
        log::finish(true)
    }
    #[cfg(not(feature = "measure"))]
    {
        // Every seed is played, even after one fails.
        let mut ok = true;
        for seed in SEEDS {
            ok &= play::episode(&pilot, &scenario, seed);
        }
        log::finish(ok)
    }
}
