//! Instruction counts from SysTick under `-icount shift=0`, where virtual
//! time advances a fixed amount per instruction: the ratio of ticks to
//! instructions comes from a loop of known length. The stack's deepest use
//! comes from painting the free RAM at boot.

use crate::config::{BuildScenario, MAX_OBSERVATION, Num, NumGame, SCRATCH, Strategy};
use crate::play::{Actions, Pilot, step};
use core::hint::black_box;
use corral_core::{Game, MAX_PURSUERS, Real, Vector};
use cortex_m::peripheral::{SYST, syst::SystClkSource};
use cortex_m_semihosting::hprintln;

const INFERENCES: u32 = 200;
const PAINT: u32 = 0xA5A5_A5A5;
/// Iterations of the calibration loop: two instructions each.
const LOOP: u32 = 1_000_000;

unsafe extern "C" {
    /// The initial stack pointer: the top of RAM (cortex-m-rt's link.x).
    static _stack_start: u32;
    /// The end of the static data (cortex-m-rt's link.x): the stack may grow
    /// down to here.
    static __sheap: u32;
}

fn stack_top() -> u32 {
    (&raw const _stack_start) as u32
}

fn stack_floor() -> u32 {
    (&raw const __sheap) as u32
}

/// Fills the free RAM below the caller's frame with a pattern.
#[inline(always)]
pub fn paint_stack() {
    let below = cortex_m::register::msp::read() - 64;
    for at in (stack_floor()..below).step_by(4) {
        // SAFETY: RAM between the statics and the live frames, written
        // before anything lives there.
        unsafe { core::ptr::write_volatile(at as *mut u32, PAINT) };
    }
}

/// Bytes of stack used since [`paint_stack`]: from the top of RAM down to
/// the deepest word no longer holding the pattern.
fn stack_peak() -> u32 {
    let top = stack_top();
    let deepest = (stack_floor()..top)
        .step_by(4)
        // SAFETY: reads of plain RAM within the stack region.
        .find(|at| unsafe { core::ptr::read_volatile(*at as *const u32) } != PAINT)
        .unwrap_or(top);
    top - deepest
}

/// SysTick ticks `f` takes (the counter runs down, 24 bits wide).
fn ticks(f: impl FnOnce()) -> u32 {
    let start = SYST::get_current();
    f();
    let end = SYST::get_current();
    start.wrapping_sub(end) & 0x00FF_FFFF
}

pub fn run(pilot: &Pilot<'_>, scenario: &BuildScenario<Num>) {
    let Some(p) = cortex_m::Peripherals::take() else {
        hprintln!("error: measuring: the core peripherals are taken");
        return;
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
    let Ok(mut game): Result<NumGame<'_>, _> =
        Game::with_strategy(scenario, Strategy::default(), 0)
    else {
        hprintln!("error: measuring: placing the agents");
        return;
    };
    let mut scratch = [0.0; SCRATCH];
    // (instructions, MACs) per inference.
    let mut inference = None;
    if let Pilot::Actor(actor) = pilot {
        let mut observed = [Num::ZERO; MAX_OBSERVATION];
        let len = game.observe(0, &mut observed).unwrap_or(0);
        let mut obs = [0.0f32; MAX_OBSERVATION];
        for (to, from) in obs.iter_mut().zip(&observed[..len]) {
            *to = from.to_f32();
        }
        let busy = ticks(|| {
            for _ in 0..INFERENCES {
                black_box(actor.forward(black_box(&obs[..len]), &mut scratch).ok());
            }
        });
        let empty = ticks(|| {
            for _ in 0..INFERENCES {
                black_box((black_box(&obs[..len]), &mut scratch));
            }
        });
        let macs: usize = (0..actor.layer_count())
            .filter_map(|k| actor.layer(k))
            .map(|l| l.inputs * l.outputs)
            .sum();
        let per = f64::from(busy.saturating_sub(empty)) * per_tick / f64::from(INFERENCES);
        inference = Some((per, macs));
    }
    let mut actions: Actions = [Vector::ZERO; MAX_PURSUERS];
    let actions = &mut actions[..scenario.pursuers()];
    let episode =
        ticks(
            || {
                while !game.state().done() && step(&mut game, pilot, actions, &mut scratch) {}
            },
        );
    // Read before any printing, whose formatting runs deeper than the game.
    let peak = stack_peak();
    let steps = game.state().step().max(1);
    if let (Some((per, macs)), Pilot::Actor(actor)) = (inference, pilot) {
        hprintln!(
            "inference {:?} v{} {:.0} instructions, {} MACs, {:.3} instructions per MAC",
            actor.weight_type(),
            actor.format_version(),
            per,
            macs,
            per / macs as f64
        );
    }
    hprintln!(
        "stack peak {} bytes (Scenario {} bytes, Game {} bytes, scratch {} bytes)",
        peak,
        size_of::<BuildScenario<Num>>(),
        size_of::<NumGame<'_>>(),
        size_of::<[f32; SCRATCH]>()
    );
    hprintln!("instructions per tick {:.2}", per_tick);
    hprintln!(
        "game step (observe + act for {} pursuers + step) {:.0} instructions over {} steps",
        scenario.pursuers(),
        f64::from(episode) * per_tick / steps as f64,
        steps
    );
}
