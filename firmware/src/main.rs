//! A pursuer team on a Cortex-M4F: the embedded actor flies every pursuer
//! through whole games of the core while the evaders follow the strategy the
//! actor was trained against. Prints, over semihosting, each pursuer's
//! command per step as the bits of its two f32s (so the host can compare
//! exactly) and each episode's outcome, then ends QEMU with the status.
//!
//! With the `measure` feature it times actor inference and game steps with
//! SysTick instead; under QEMU's `-icount shift=0` those are instruction
//! counts (see `firmware/measure`).
//!
//! The game runs in f32; a fixed-point game would be one more feature
//! choosing the core's fixed-point scalar where `step` and `play` name the
//! game.
#![no_std]
#![no_main]

use core::fmt::Display;
use corral_core::{Actor, Game, Scenario, Vec2};
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};

/// The actor file, 4-byte aligned so int8 weights load as whole words.
#[repr(C, align(4))]
struct Aligned<T: ?Sized>(T);

static ACTOR: &Aligned<[u8]> = &Aligned(*include_bytes!(env!("CORRAL_ACTOR_PATH")));

/// Seeds of the episodes played.
#[cfg(not(feature = "measure"))]
const SEEDS: core::ops::Range<u64> = 0..3;
/// Scratch cells for inference: enough for a 2x64 float actor.
const SCRATCH: usize = 128;
/// The longest observation the core builds (8 pursuers, 8 evaders, 4 obstacles).
const MAX_OBSERVATION: usize = 64;

/// Ends QEMU with `status` (semihosting); waits if no debugger listens.
fn exit(status: debug::ExitStatus) -> ! {
    debug::exit(status);
    loop {
        cortex_m::asm::wfi();
    }
}

/// Prints `what: error` and ends QEMU with a failure status.
fn fail(what: &str, error: impl Display) -> ! {
    hprintln!("error: {}: {}", what, error);
    exit(debug::EXIT_FAILURE)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    fail("panic", info)
}

fn check<T, E: Display>(what: &str, r: Result<T, E>) -> T {
    r.unwrap_or_else(|e| fail(what, e))
}

#[entry]
fn main() -> ! {
    #[cfg(feature = "measure")]
    measure::paint_stack();
    let actor = check("parsing the embedded actor", Actor::parse(&ACTOR.0));
    let scenario = check(
        "the scenario the actor records",
        Scenario::new(&actor.meta().scenario_params(), &[]),
    );
    check(
        "the actor and its scenario",
        actor.check_scenario(&scenario),
    );
    if actor.scratch_len() > SCRATCH {
        fail(
            "the actor needs more scratch than the firmware has",
            actor.scratch_len(),
        );
    }
    #[cfg(feature = "measure")]
    measure::run(&actor, &scenario);
    #[cfg(not(feature = "measure"))]
    for seed in SEEDS {
        play(&actor, &scenario, seed);
    }
    exit(debug::EXIT_SUCCESS)
}

/// Lets every pursuer act on its own observation, then steps the game.
fn step(game: &mut Game<'_>, actor: &Actor<'_>, actions: &mut [Vec2], scratch: &mut [f32]) {
    let mut obs = [0.0; MAX_OBSERVATION];
    for (i, a) in actions.iter_mut().enumerate() {
        let len = check("observing", game.observe(i, &mut obs));
        *a = check("inference", actor.act(&obs[..len], scratch));
    }
    check("stepping", game.step(actions));
}

/// One episode, printing `a STEP PURSUER XBITS YBITS` per command and
/// `end SEED STEPS SUCCESS` at the end.
#[cfg(not(feature = "measure"))]
fn play(actor: &Actor<'_>, scenario: &Scenario, seed: u64) {
    let mut game = check("placing the agents", Game::new(scenario, seed));
    let mut actions = [Vec2::ZERO; corral_core::MAX_PURSUERS];
    let actions = &mut actions[..scenario.pursuers()];
    let mut scratch = [0.0; SCRATCH];
    while !game.state().done() {
        let t = game.state().step();
        step(&mut game, actor, actions, &mut scratch);
        for (i, a) in actions.iter().enumerate() {
            hprintln!("a {} {} {:08x} {:08x}", t, i, a.x.to_bits(), a.y.to_bits());
        }
    }
    let s = game.state();
    hprintln!("end {} {} {}", seed, s.step(), u8::from(s.success()));
}

#[cfg(feature = "measure")]
mod measure {
    //! Instruction counts from SysTick under `-icount shift=0`, where virtual
    //! time advances a fixed amount per instruction: the ratio of ticks to
    //! instructions comes from a loop of known length.

    use super::{MAX_OBSERVATION, SCRATCH, check, step};
    use core::hint::black_box;
    use corral_core::{Actor, Game, MAX_PURSUERS, Scenario, Vec2};
    use cortex_m::peripheral::{SYST, syst::SystClkSource};
    use cortex_m_semihosting::hprintln;

    const INFERENCES: u32 = 200;
    /// Stack below the entry point painted to find the deepest use.
    const PAINTED: u32 = 64 * 1024;
    const PAINT: u32 = 0xA5A5_A5A5;

    unsafe extern "C" {
        /// The initial stack pointer: the top of RAM (cortex-m-rt's link.x).
        static _stack_start: u32;
    }

    fn stack_top() -> u32 {
        (&raw const _stack_start) as u32
    }

    /// Fills the stack below the caller's frame with a pattern.
    #[inline(always)]
    pub(super) fn paint_stack() {
        let below = cortex_m::register::msp::read() - 256;
        for at in (stack_top() - PAINTED..below).step_by(4) {
            // SAFETY: RAM below the live frames (the board has 4 MiB, the
            // firmware uses far less), written before anything lives there.
            unsafe { core::ptr::write_volatile(at as *mut u32, PAINT) };
        }
    }

    /// Bytes of stack used since [`paint_stack`]: from the top of RAM down
    /// to the deepest word no longer holding the pattern.
    fn stack_peak() -> u32 {
        let top = stack_top();
        let deepest = (top - PAINTED..top)
            .step_by(4)
            // SAFETY: reads of plain RAM within the stack region.
            .find(|at| unsafe { core::ptr::read_volatile(*at as *const u32) } != PAINT)
            .unwrap_or(top);
        top - deepest
    }
    /// Iterations of the calibration loop: two instructions each.
    const LOOP: u32 = 1_000_000;

    /// SysTick ticks `f` takes (the counter runs down, 24 bits wide).
    fn ticks(f: impl FnOnce()) -> u32 {
        let start = SYST::get_current();
        f();
        let end = SYST::get_current();
        start.wrapping_sub(end) & 0x00FF_FFFF
    }

    pub(super) fn run(actor: &Actor<'_>, scenario: &Scenario) {
        let Some(p) = cortex_m::Peripherals::take() else {
            super::fail("measuring", "the core peripherals are taken");
        };
        let mut syst = p.SYST;
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.enable_counter();
        let calibration = ticks(|| {
            // SAFETY: a register-only countdown loop.
            unsafe {
                core::arch::asm!("2:", "subs {n}, #1", "bne 2b", n = inout(reg) LOOP => _, options(nomem, nostack));
            }
        });
        let per_tick = f64::from(2 * LOOP) / f64::from(calibration);
        let mut game = check("placing the agents", Game::new(scenario, 0));
        let mut obs = [0.0; MAX_OBSERVATION];
        let len = check("observing", game.observe(0, &mut obs));
        let mut scratch = [0.0; SCRATCH];
        let inference = ticks(|| {
            for _ in 0..INFERENCES {
                black_box(actor.forward(black_box(&obs[..len]), &mut scratch).ok());
            }
        });
        let empty = ticks(|| {
            for _ in 0..INFERENCES {
                black_box((black_box(&obs[..len]), &mut scratch));
            }
        });
        let per_inference =
            f64::from(inference.saturating_sub(empty)) * per_tick / f64::from(INFERENCES);
        let macs: usize = (0..actor.layer_count())
            .filter_map(|k| actor.layer(k))
            .map(|l| l.inputs * l.outputs)
            .sum();
        let mut actions = [Vec2::ZERO; MAX_PURSUERS];
        let actions = &mut actions[..scenario.pursuers()];
        let episode = ticks(|| {
            while !game.state().done() {
                step(&mut game, actor, actions, &mut scratch);
            }
        });
        let steps = game.state().step().max(1);
        hprintln!(
            "stack peak {} bytes (Scenario {} bytes, Game {} bytes, scratch {} bytes)",
            stack_peak(),
            size_of::<Scenario>(),
            size_of::<Game<'_>>(),
            size_of::<[f32; SCRATCH]>()
        );
        hprintln!("instructions per tick {:.2}", per_tick);
        hprintln!(
            "inference {:?} {:.0} instructions, {} MACs, {:.3} instructions per MAC",
            actor.weight_type(),
            per_inference,
            macs,
            per_inference / macs as f64
        );
        hprintln!(
            "game step (observe + act for {} pursuers + step) {:.0} instructions over {} steps",
            scenario.pursuers(),
            f64::from(episode) * per_tick / steps as f64,
            steps
        );
    }
}
