//! The firmware's log: semihosting under QEMU (`qemu`), which also ends QEMU
//! with the firmware's status, or defmt over RTT on a real board (`rtt`),
//! which flashes no formatting code. Lines are the same either way:
//! `a STEP PURSUER XBITS YBITS` per command, `end SEED STEPS SUCCESS` per
//! episode, `error: WHAT: ERROR` when something fails.

/// What the log can print: `Display` for semihosting, `defmt::Format` for RTT.
#[cfg(feature = "qemu")]
pub trait Loggable: core::fmt::Display {}
#[cfg(feature = "qemu")]
impl<T: core::fmt::Display + ?Sized> Loggable for T {}
/// What the log can print: `Display` for semihosting, `defmt::Format` for RTT.
#[cfg(feature = "rtt")]
pub trait Loggable: defmt::Format {}
#[cfg(feature = "rtt")]
impl<T: defmt::Format + ?Sized> Loggable for T {}

#[cfg(feature = "rtt")]
use defmt_rtt as _;

#[cfg(not(feature = "measure"))]
/// Pursuer `pursuer`'s command at `step`, as the bits of its two f32s (so the
/// host can compare exactly).
pub fn command(step: usize, pursuer: usize, x: f32, y: f32) {
    let (x, y) = (x.to_bits(), y.to_bits());
    #[cfg(feature = "qemu")]
    cortex_m_semihosting::hprintln!("a {} {} {:08x} {:08x}", step, pursuer, x, y);
    #[cfg(feature = "rtt")]
    defmt::println!("a {} {} {=u32:08x} {=u32:08x}", step, pursuer, x, y);
}

#[cfg(not(feature = "measure"))]
/// The end of episode `seed`.
pub fn end(seed: u64, steps: usize, success: bool) {
    #[cfg(feature = "qemu")]
    cortex_m_semihosting::hprintln!("end {} {} {}", seed, steps, u8::from(success));
    #[cfg(feature = "rtt")]
    defmt::println!("end {} {} {}", seed, steps, u8::from(success));
}

/// `error: WHAT: ERROR`. Never inlined: the step path's test for panics
/// stops at this symbol (formatting an error may have its own checks).
#[inline(never)]
pub fn error(what: &str, error: &(impl Loggable + ?Sized)) {
    #[cfg(feature = "qemu")]
    cortex_m_semihosting::hprintln!("error: {}: {}", what, error);
    #[cfg(feature = "rtt")]
    defmt::println!("error: {}: {}", what, error);
}

/// Ends the run: QEMU exits with the status; a board says it and sleeps.
pub fn finish(success: bool) -> ! {
    #[cfg(feature = "rtt")]
    defmt::println!("finished: {}", if success { "ok" } else { "failed" });
    #[cfg(feature = "qemu")]
    cortex_m_semihosting::debug::exit(if success {
        cortex_m_semihosting::debug::EXIT_SUCCESS
    } else {
        cortex_m_semihosting::debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::wfi();
    }
}
