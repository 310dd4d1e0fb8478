//! Integer arithmetic of int8 actors, the TensorFlow Lite Micro scheme:
//! `real = scale * (q - zero_point)`, weights symmetric per output channel,
//! activations asymmetric per tensor, int32 biases at `s_in * s_w`, and
//! requantisation by a Q31 multiplier and a power-of-two shift.
//!
//! The rounding is the reference kernels' (gemmlowp's), so an actor gives the
//! same int8 activations here as in TFLite Micro or CMSIS-NN.
//!
//! The dot products use Cortex-M4 DSP instructions (`SXTB16`, `SMLAD`) when
//! built for a `thumbv7em` core (see build.rs) and the same integer arithmetic in plain
//! Rust elsewhere; both give the same bits.

use super::format::wide::block_bytes;

/// `(m, shift)` with `real ≈ m * 2^(shift - 31)`, `m` in `[2^30, 2^31)`:
/// TFLite's `QuantizeMultiplier`. Zero, negative, non-finite and too small
/// values give `(0, 0)` (the output is then the zero point); values of
/// `2^31` or more are capped at the largest representable multiplier.
#[must_use]
pub fn quantize_multiplier(real: f64) -> (i32, i32) {
    if !(real.is_finite() && real > 0.0) {
        return (0, 0);
    }
    let (fraction, mut shift) = libm::frexp(real);
    // fraction in [0.5, 1): Q31 with rounding may reach 2^31 exactly.
    let mut q = libm::round(fraction * (1u64 << 31) as f64) as i64;
    if q == 1 << 31 {
        q /= 2;
        shift += 1;
    }
    if shift < -31 {
        return (0, 0);
    }
    if shift > 30 {
        return (i32::MAX, 30);
    }
    (q as i32, shift)
}

/// `round(a * b / 2^31)`, halves rounded up, saturating the one overflow
/// (`i32::MIN * i32::MIN`): gemmlowp's `SaturatingRoundingDoublingHighMul`.
///
/// The reference adds a sign-dependent nudge and truncates towards zero;
/// for a negative product that truncation is the floor of the product plus
/// `2^30`, the same as for a positive one, so one arithmetic shift does both.
#[must_use]
#[inline]
pub fn saturating_rounding_doubling_high_mul(a: i32, b: i32) -> i32 {
    if a == i32::MIN && b == i32::MIN {
        return i32::MAX;
    }
    ((i64::from(a) * i64::from(b) + (1 << 30)) >> 31) as i32
}

/// `x / 2^exponent` rounded to nearest, halves away from zero, for
/// `exponent` in `0..=31`: gemmlowp's `RoundingDivideByPOT`.
#[must_use]
#[inline]
pub fn rounding_divide_by_pot(x: i32, exponent: u32) -> i32 {
    let exponent = exponent.min(31);
    let mask = ((1i64 << exponent) - 1) as i32;
    let remainder = x & mask;
    let threshold = (mask >> 1) + i32::from(x < 0);
    (x >> exponent) + i32::from(remainder > threshold)
}

/// `x * m * 2^(shift - 31)` with the reference rounding:
/// TFLite's `MultiplyByQuantizedMultiplier`. A positive `shift` multiplies
/// first (wrapping, as the reference's int32 product does in practice);
/// `shift` is limited to `-31..=30`.
#[must_use]
#[inline]
pub fn multiply_by_quantized_multiplier(x: i32, m: i32, shift: i32) -> i32 {
    let shift = shift.clamp(-31, 30);
    let left = shift.max(0) as u32;
    let right = (-shift).max(0) as u32;
    rounding_divide_by_pot(
        saturating_rounding_doubling_high_mul(x.wrapping_shl(left), m),
        right,
    )
}

/// [`multiply_by_quantized_multiplier`] for parameters the actor parser
/// has checked (`m >= 0`, `shift` in `-31..=30`): the saturating case
/// `i32::MIN * i32::MIN` cannot occur, which saves its test per output.
#[must_use]
#[inline(always)]
pub(crate) fn requantize(x: i32, m: i32, shift: i32) -> i32 {
    let left = shift.max(0) as u32;
    let right = (-shift).max(0) as u32;
    let high = (i64::from(x.wrapping_shl(left)) * i64::from(m) + (1 << 30)) >> 31;
    rounding_divide_by_pot(high as i32, right)
}

/// The int8 value nearest `x / scale + zero_point`, halves away from zero
/// (TFLite's `Quantize`); NaN gives the zero point.
#[must_use]
pub fn quantize(x: f32, scale: f32, zero_point: i32) -> i8 {
    let t = x / scale;
    // Round half away from zero from the truncation: `t - trunc(t)` is
    // exact, so this is `roundf` without its bit manipulation. `as`
    // saturates (and maps NaN to 0), so huge values cannot wrap round.
    let whole = t as i32;
    let fraction = t - whole as f32;
    let q = whole
        .saturating_add(i32::from(fraction >= 0.5))
        .saturating_sub(i32::from(fraction <= -0.5));
    q.saturating_add(zero_point).clamp(-128, 127) as i8
}

/// Eight bytes of int8 weights `w` against four pre-expanded inputs packed as
/// `xa = (x0, x2)` and `xb = (x1, x3)` (low half first): adds
/// `w0 x0 + w1 x1 + w2 x2 + w3 x3` to `acc` for one word of weights.
#[inline(always)]
pub(crate) fn dot4(acc: i32, w: u32, xa: u32, xb: u32) -> i32 {
    smlad(sxtb16_ror8(w), xb, smlad(sxtb16(w), xa, acc))
}

/// Packs four int16 values as the two words [`dot4`] reads.
#[must_use]
#[inline]
pub(crate) fn pack4(x: [i16; 4]) -> (u32, u32) {
    let half = |v: i16| u32::from(v as u16);
    (
        half(x[0]) | (half(x[2]) << 16),
        half(x[1]) | (half(x[3]) << 16),
    )
}

/// Two int16 values (given as i32) packed low half first: one `SMLAD` operand.
#[must_use]
#[inline(always)]
pub(crate) fn pack2(lo: i32, hi: i32) -> u32 {
    u32::from(lo as u16) | (u32::from(hi as u16) << 16)
}

/// `clamp((high32((x << l) * m) + c) >> r, -128, 127)`: a wide layer's
/// requantisation of accumulator `x` (see `format/wide.rs`), which `SMMLA`
/// and `SSAT` compute in two instructions. `high32` floors, as `SMMLA` does.
#[must_use]
#[inline(always)]
pub fn requantize_wide(x: i32, m: i32, l: u32, c: i32, r: u32) -> i32 {
    let high = ((i64::from(x.wrapping_shl(l)) * i64::from(m)) >> 32) as i32;
    high.wrapping_add(c).wrapping_shr(r).clamp(-128, 127)
}

/// One block of 4 outputs of a wide layer in plain Rust: `block` is the
/// block's bytes (biases, weights, requantisation), `input` the packed
/// input pairs; returns the outputs minus the zero point, at least the
/// floor, packed in two words. `zeros` and `floors` hold the layer's zero
/// point and floor (0 for ReLU, -32768 otherwise) in both halves. No read can
/// go out of bounds: a short block reads zeros (the parser has checked the
/// lengths).
/// The little-endian word at byte `at`, or 0 past the end: a read that
/// cannot panic, for the step path.
#[inline(always)]
pub(crate) fn le_word(bytes: &[u8], at: usize) -> u32 {
    bytes
        .get(at..)
        .and_then(|w| w.first_chunk::<4>())
        .map_or(0, |w| u32::from_le_bytes(*w))
}

pub(crate) fn wide_block_plain(block: &[u8], input: &[f32], zeros: u32, floors: u32) -> (u32, u32) {
    let (zero, floor) = (
        i32::from(zeros as u16 as i16),
        i32::from(floors as u16 as i16),
    );
    let word = |at: usize| le_word(block, at);
    let mut acc = [0, 1, 2, 3].map(|j| word(4 * j) as i32);
    for (k, x) in input.iter().enumerate() {
        let x = x.to_bits();
        for (j, a) in acc.iter_mut().enumerate() {
            *a = smlad(word(16 + 16 * k + 4 * j), x, *a);
        }
    }
    let requant = 16 + 16 * input.len();
    let mut v = [0; 4];
    for (j, (v, acc)) in v.iter_mut().zip(acc).enumerate() {
        let at = requant + 16 * j;
        let q = requantize_wide(
            acc,
            word(at) as i32,
            word(at + 4),
            word(at + 8) as i32,
            word(at + 12),
        );
        *v = (q - zero).max(floor);
    }
    (pack2(v[0], v[1]), pack2(v[2], v[3]))
}

/// A wide layer's blocks, one after another, in plain Rust: `blocks` holds
/// them back to back (see [`wide_block_plain`]), `out` receives two words
/// per block.
pub(crate) fn wide_layer_plain(
    blocks: &[u8],
    input: &[f32],
    out: &mut [f32],
    zeros: u32,
    floors: u32,
) {
    // Each input word holds a pair of inputs.
    let size = block_bytes(2 * input.len());
    for (k, cells) in out.as_chunks_mut::<2>().0.iter_mut().enumerate() {
        let Some(block) = blocks.get(k * size..).and_then(|b| b.get(..size)) else {
            break;
        };
        let (lo, hi) = wide_block_plain(block, input, zeros, floors);
        cells[0] = f32::from_bits(lo);
        cells[1] = f32::from_bits(hi);
    }
}

/// [`wide_layer_plain`] on a core without the DSP instructions.
#[cfg(not(corral_arm_dsp))]
#[inline(always)]
pub(crate) fn wide_layer(blocks: &[u8], input: &[f32], out: &mut [f32], zeros: u32, floors: u32) {
    wide_layer_plain(blocks, input, out, zeros, floors);
}

/// [`wide_layer_plain`] as one DSP kernel: per block, `LDM` loads four
/// outputs' weight pairs at once and `SMLAD` takes two products per
/// instruction (28 instructions per 32 MACs); requantisation is `LSL`,
/// `SMMLA`, `ASR`, `SSAT` per output, then the zero point and ReLU on both
/// halves of a packed word (`SSUB16`, `SEL`). The layer's constants live in
/// a stack frame of six words. `blocks` must be word-aligned; a layer
/// the kernel cannot take goes to the plain path, which gives the same bits.
#[cfg(corral_arm_dsp)]
pub(crate) fn wide_layer(blocks: &[u8], input: &[f32], out: &mut [f32], zeros: u32, floors: u32) {
    let iters = input.len() / 2;
    let count = out.len() / 2;
    let fits = blocks.len() >= count * block_bytes(2 * input.len());
    if iters == 0 || input.len() % 2 != 0 || count == 0 || !fits {
        return wide_layer_plain(blocks, input, out, zeros, floors);
    }
    // SAFETY: `blocks` holds `count` whole blocks (16 bias bytes, 16 bytes
    // per input word, 64 requantisation bytes) at a word address (the
    // caller checks the blob's alignment; every field is a whole number of
    // words from its start); `input` holds `2 * iters` cells read as words;
    // `out` has room for the `2 * count` words stored; the frame pushed is
    // popped, leaving the stack and r10, r11 as they were.
    unsafe {
        core::arch::asm!(
            "push {{r0, r1, r2, r3, r10, r11}}",
            "3:",
            "ldrd r11, lr, [sp]",
            "ldm r12!, {{r0, r1, r2, r3}}",
            "2:",
            "ldr r10, [r11], #4",
            "ldm r12!, {{r4, r5, r8, r9}}",
            "smlad r0, r4, r10, r0",
            "smlad r1, r5, r10, r1",
            "smlad r2, r8, r10, r2",
            "smlad r3, r9, r10, r3",
            "ldr r10, [r11], #4",
            "ldm r12!, {{r4, r5, r8, r9}}",
            "smlad r0, r4, r10, r0",
            "smlad r1, r5, r10, r1",
            "smlad r2, r8, r10, r2",
            "smlad r3, r9, r10, r3",
            "subs lr, lr, #1",
            "bne 2b",
            "ldm r12!, {{r4, r5, r8, r9}}",
            "lsl r0, r0, r5",
            "smmla r0, r0, r4, r8",
            "asr r0, r0, r9",
            "ssat r0, #8, r0",
            "ldm r12!, {{r4, r5, r8, r9}}",
            "lsl r1, r1, r5",
            "smmla r1, r1, r4, r8",
            "asr r1, r1, r9",
            "ssat r1, #8, r1",
            "ldm r12!, {{r4, r5, r8, r9}}",
            "lsl r2, r2, r5",
            "smmla r2, r2, r4, r8",
            "asr r2, r2, r9",
            "ssat r2, #8, r2",
            "ldm r12!, {{r4, r5, r8, r9}}",
            "lsl r3, r3, r5",
            "smmla r3, r3, r4, r8",
            "asr r3, r3, r9",
            "ssat r3, #8, r3",
            "ldrd r10, r11, [sp, #16]",
            "pkhbt r0, r0, r1, lsl #16",
            "pkhbt r1, r2, r3, lsl #16",
            "ssub16 r0, r0, r10",
            "ssub16 r1, r1, r10",
            "ssub16 r2, r0, r11",
            "sel r0, r0, r11",
            "ssub16 r2, r1, r11",
            "sel r1, r1, r11",
            "ldrd r2, r3, [sp, #8]",
            "stm r2!, {{r0, r1}}",
            "subs r3, r3, #1",
            "strd r2, r3, [sp, #8]",
            "bne 3b",
            "add sp, sp, #16",
            "pop {{r10, r11}}",
            inout("r0") input.as_ptr() => _,
            inout("r1") iters => _,
            inout("r2") out.as_mut_ptr() => _,
            inout("r3") count => _,
            inout("r12") blocks.as_ptr() => _,
            in("r10") zeros,
            in("r11") floors,
            out("r4") _,
            out("r5") _,
            out("r8") _,
            out("r9") _,
            out("lr") _,
        );
    }
}

#[cfg(corral_arm_dsp)]
mod dsp {
    use core::arch::asm;

    /// Bytes 0 and 2 of `w`, sign-extended into the two halfwords.
    #[inline(always)]
    pub(crate) fn sxtb16(w: u32) -> u32 {
        let r;
        // SAFETY: a register-only instruction of every DSP-capable core.
        unsafe {
            asm!("sxtb16 {r}, {w}", r = lateout(reg) r, w = in(reg) w, options(pure, nomem, nostack, preserves_flags))
        };
        r
    }

    /// Bytes 1 and 3 of `w`, sign-extended into the two halfwords.
    #[inline(always)]
    pub(crate) fn sxtb16_ror8(w: u32) -> u32 {
        let r;
        // SAFETY: as above.
        unsafe {
            asm!("sxtb16 {r}, {w}, ror #8", r = lateout(reg) r, w = in(reg) w, options(pure, nomem, nostack, preserves_flags))
        };
        r
    }

    /// `acc + a.lo * b.lo + a.hi * b.hi` over signed halfwords, wrapping.
    #[inline(always)]
    pub(crate) fn smlad(a: u32, b: u32, acc: i32) -> i32 {
        let r;
        // SAFETY: as above; SMLAD sets only the sticky Q flag.
        unsafe {
            asm!("smlad {r}, {a}, {b}, {acc}", r = lateout(reg) r, a = in(reg) a, b = in(reg) b, acc = in(reg) acc, options(pure, nomem, nostack))
        };
        r
    }
}

#[cfg(not(corral_arm_dsp))]
mod dsp {
    fn halves(v: u32) -> (i32, i32) {
        (
            i32::from(v as u16 as i16),
            i32::from((v >> 16) as u16 as i16),
        )
    }

    fn join(lo: i32, hi: i32) -> u32 {
        (lo as u16 as u32) | ((hi as u16 as u32) << 16)
    }

    /// Bytes 0 and 2 of `w`, sign-extended into the two halfwords.
    #[inline(always)]
    pub(crate) fn sxtb16(w: u32) -> u32 {
        join(i32::from(w as u8 as i8), i32::from((w >> 16) as u8 as i8))
    }

    /// Bytes 1 and 3 of `w`, sign-extended into the two halfwords.
    #[inline(always)]
    pub(crate) fn sxtb16_ror8(w: u32) -> u32 {
        sxtb16(w.rotate_right(8))
    }

    /// `acc + a.lo * b.lo + a.hi * b.hi` over signed halfwords, wrapping.
    #[inline(always)]
    pub(crate) fn smlad(a: u32, b: u32, acc: i32) -> i32 {
        let ((a0, a1), (b0, b1)) = (halves(a), halves(b));
        acc.wrapping_add(a0 * b0).wrapping_add(a1 * b1)
    }
}

use dsp::{smlad, sxtb16, sxtb16_ror8};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::format::wide::{MAX_RIGHT, Requant};

    /// gemmlowp's definition, written out step by step as the oracle.
    fn reference_srdhm(a: i32, b: i32) -> i32 {
        let overflow = a == b && a == i32::MIN;
        let ab = i64::from(a) * i64::from(b);
        let nudge: i64 = if ab >= 0 { 1 << 30 } else { 1 - (1 << 30) };
        // Rust's `/` truncates towards zero, as C++'s does.
        let high = ((ab + nudge) / (1i64 << 31)) as i32;
        if overflow { i32::MAX } else { high }
    }

    fn reference_rdbpot(x: i32, exponent: u32) -> i32 {
        let mask = ((1i64 << exponent) - 1) as i32;
        let remainder = x & mask;
        let threshold = (mask >> 1) + if x < 0 { 1 } else { 0 };
        (x >> exponent) + if remainder > threshold { 1 } else { 0 }
    }

    fn reference_mbqm(x: i32, m: i32, shift: i32) -> i32 {
        let left = if shift > 0 { shift } else { 0 };
        let right = if shift > 0 { 0 } else { -shift };
        reference_rdbpot(reference_srdhm(x.wrapping_mul(1 << left), m), right as u32)
    }

    const EDGES: [i32; 15] = [
        i32::MIN,
        i32::MIN + 1,
        -(1 << 30) - 1,
        -(1 << 30),
        -65_536,
        -3,
        -2,
        -1,
        0,
        1,
        2,
        3,
        1 << 30,
        i32::MAX - 1,
        i32::MAX,
    ];

    #[test]
    fn high_mul_matches_the_reference_on_edges() {
        for a in EDGES {
            for b in EDGES {
                assert_eq!(
                    saturating_rounding_doubling_high_mul(a, b),
                    reference_srdhm(a, b),
                    "{a} * {b}"
                );
            }
        }
        assert_eq!(
            saturating_rounding_doubling_high_mul(i32::MIN, i32::MIN),
            i32::MAX
        );
        // Exact halves: +0.5 rounds up, -0.5 rounds up too (towards +inf).
        assert_eq!(saturating_rounding_doubling_high_mul(1, 1 << 30), 1);
        assert_eq!(saturating_rounding_doubling_high_mul(-1, 1 << 30), 0);
    }

    #[test]
    fn divide_by_pot_rounds_halves_away_from_zero() {
        assert_eq!(rounding_divide_by_pot(5, 1), 3);
        assert_eq!(rounding_divide_by_pot(-5, 1), -3);
        assert_eq!(rounding_divide_by_pot(-6, 2), -2);
        assert_eq!(rounding_divide_by_pot(-7, 2), -2);
        assert_eq!(rounding_divide_by_pot(i32::MAX, 1), 1 << 30);
        assert_eq!(rounding_divide_by_pot(i32::MIN, 31), -1);
        for x in EDGES {
            for e in 0..=31 {
                assert_eq!(
                    rounding_divide_by_pot(x, e),
                    reference_rdbpot(x, e),
                    "{x} >> {e}"
                );
            }
        }
    }

    #[test]
    fn requantisation_matches_the_reference() {
        let multipliers = [0, 1 << 30, 1_518_500_250, i32::MAX - 1, i32::MAX, i32::MIN];
        for x in EDGES {
            for m in multipliers {
                for shift in -31..=30 {
                    assert_eq!(
                        multiply_by_quantized_multiplier(x, m, shift),
                        reference_mbqm(x, m, shift),
                        "{x} * {m} << {shift}"
                    );
                }
            }
        }
        let mut rng = crate::num::rng::Rng::new(3);
        for _ in 0..100_000 {
            let x = rng.next_u64() as i32 >> (rng.next_u64() % 24);
            let m = (rng.next_u64() as u32 >> 1) as i32;
            let shift = (rng.next_u64() % 40) as i32 - 31;
            assert_eq!(
                multiply_by_quantized_multiplier(x, m, shift),
                reference_mbqm(x, m, shift)
            );
        }
    }

    #[test]
    fn requantize_is_the_reference_for_checked_parameters() {
        let mut rng = crate::num::rng::Rng::new(4);
        for _ in 0..100_000 {
            let x = rng.next_u64() as i32 >> (rng.next_u64() % 32);
            let m = (rng.next_u64() as u32 >> 1) as i32;
            let shift = (rng.next_u64() % 62) as i32 - 31;
            assert_eq!(requantize(x, m, shift), reference_mbqm(x, m, shift));
        }
        for x in EDGES {
            for shift in -31..=30 {
                for m in [0, 1 << 30, i32::MAX] {
                    assert_eq!(requantize(x, m, shift), reference_mbqm(x, m, shift));
                }
            }
        }
    }

    #[test]
    fn quantize_multiplier_is_tflites() {
        assert_eq!(quantize_multiplier(0.5), (1 << 30, 0));
        assert_eq!(quantize_multiplier(1.0), (1 << 30, 1));
        assert_eq!(quantize_multiplier(0.25), (1 << 30, -1));
        // Rounding up to 2^31 moves to the next exponent.
        assert_eq!(quantize_multiplier(1.0 - 1e-12), (1 << 30, 1));
        assert_eq!(quantize_multiplier(0.0), (0, 0));
        assert_eq!(quantize_multiplier(-1.0), (0, 0));
        assert_eq!(quantize_multiplier(f64::NAN), (0, 0));
        assert_eq!(quantize_multiplier(1e-12), (0, 0));
        assert_eq!(quantize_multiplier(1e12), (i32::MAX, 30));
        for real in [0.003_921_568_6, 0.1, 0.72, 3.7, 1234.5] {
            let (m, shift) = quantize_multiplier(real);
            let back = f64::from(m) * 2f64.powi(shift - 31);
            assert!((back / real - 1.0).abs() < 1e-9, "{real}");
            assert!((1 << 30..=i32::MAX).contains(&m));
            // And applying it is the rounded product.
            let x = 1_000_000;
            let y = multiply_by_quantized_multiplier(x, m, shift);
            assert!((f64::from(y) - real * f64::from(x)).abs() <= 0.5 + 1e-6 * real * 1e6);
        }
    }

    #[test]
    fn quantize_rounds_as_roundf_does() {
        let reference = |x: f32, scale: f32, zero: i32| {
            (libm::roundf(x / scale) as i32)
                .saturating_add(zero)
                .clamp(-128, 127) as i8
        };
        let mut rng = crate::num::rng::Rng::new(11);
        let specials = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -2.5,
            0.499_999_97,
            -0.499_999_97,
            1e-40,
            3e9,
            -3e9,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        for x in specials {
            for (scale, zero) in [(1.0, 0), (0.1, -5), (0.003, 100)] {
                assert_eq!(
                    quantize(x, scale, zero),
                    reference(x, scale, zero),
                    "{x} / {scale}"
                );
            }
        }
        for _ in 0..300_000 {
            let x = f32::from_bits(rng.next_u64() as u32);
            let x = if x.is_finite() { x % 400.0 } else { x };
            let scale = 0.001 + (rng.next_u64() % 1000) as f32 * 0.01;
            let zero = (rng.next_u64() % 256) as i32 - 128;
            assert_eq!(
                quantize(x, scale, zero),
                reference(x, scale, zero),
                "{x} / {scale}"
            );
        }
    }

    #[test]
    fn saturation_and_rounding_of_inputs() {
        assert_eq!(quantize(0.0, 0.1, -5), -5);
        assert_eq!(quantize(0.25, 0.1, 0), 3); // 2.5 rounds away from zero
        assert_eq!(quantize(-0.25, 0.1, 0), -3);
        assert_eq!(quantize(1e30, 0.1, 0), 127);
        assert_eq!(quantize(-1e30, 0.1, 100), -128);
        assert_eq!(quantize(f32::NAN, 0.1, 7), 7);
    }

    #[test]
    fn dot4_is_the_four_products() {
        let mut rng = crate::num::rng::Rng::new(9);
        for _ in 0..10_000 {
            let w: [i8; 4] = core::array::from_fn(|_| rng.next_u64() as i8);
            let x: [i16; 4] = core::array::from_fn(|_| (rng.next_u64() % 511) as i16 - 255);
            let acc = rng.next_u64() as i32 >> 4;
            let word = u32::from_le_bytes(w.map(|v| v as u8));
            let (xa, xb) = pack4(x);
            let want = (0..4).fold(acc, |s, k| s + i32::from(w[k]) * i32::from(x[k]));
            assert_eq!(dot4(acc, word, xa, xb), want);
        }
    }

    #[test]
    fn large_right_shifts_trade_multiplier_bits_and_keep_the_value() {
        // shift -31: r would be 30, beyond what `z 2^r` leaves room for.
        let (m, shift) = (1_518_500_250, -31);
        for zero in [-128, 0, 127] {
            let r = Requant::of(m, shift, zero);
            assert_eq!((r.left, r.right), (0, MAX_RIGHT));
            assert_eq!(r.multiplier, ((i64::from(m) + 127) >> 7) as i32);
            let x = 1 << 30;
            let exact = (f64::from(x) * f64::from(m) * 2f64.powi(shift - 31)).round() as i32;
            let got = requantize_wide(x, r.multiplier, r.left, r.rounding, r.right);
            assert!(
                (got - (exact + zero).clamp(-128, 127)).abs() <= 1,
                "{zero}: {got}"
            );
        }
        // In range, nothing is dropped.
        let r = Requant::of(m, -8, 5);
        assert_eq!((r.multiplier, r.left, r.right), (m, 0, 7));
        assert_eq!(r.rounding, 64 + (5 << 7));
    }
}
