//! Q12.20 fixed point against a reference in i128 written another way: sums
//! and differences clamp, products and dot products round half up,
//! quotients round to nearest with ties away from zero, roots round to
//! nearest, and nothing overflows on the way.
#![no_main]

use corral_core::{Fixed, FixedVec2, Real, Vector};
use libfuzzer_sys::fuzz_target;

const ONE: i128 = 1 << 20;

fn clamp(x: i128) -> i32 {
    x.clamp(i128::from(i32::MIN), i128::from(i32::MAX)) as i32
}

/// `x / 2^20` rounded half up: floor((2x + 2^20) / 2^21).
fn round_shift(x: i128) -> i32 {
    clamp((2 * x + ONE).div_euclid(2 * ONE))
}

fn div_reference(a: i128, b: i128) -> i32 {
    if b == 0 {
        return match a.signum() {
            1 => i32::MAX,
            -1 => i32::MIN,
            _ => 0,
        };
    }
    let (n, d) = ((a * ONE).abs(), b.abs());
    let magnitude = (2 * n + d) / (2 * d);
    clamp(if (a < 0) == (b < 0) {
        magnitude
    } else {
        -magnitude
    })
}

/// The root of `v * 2^20`, rounded to nearest, by bisection.
fn sqrt_reference(v: i128) -> i32 {
    if v <= 0 {
        return 0;
    }
    let target = v * ONE;
    let (mut lo, mut hi) = (0i128, 1i128 << 26);
    while lo < hi {
        let mid = (lo + hi + 1) / 2;
        if mid * mid <= target {
            lo = mid
        } else {
            hi = mid - 1
        }
    }
    // Round up when target is past (lo + 1/2)^2 = lo^2 + lo + 1/4.
    clamp(if 4 * target > 4 * (lo * lo + lo) + 1 {
        lo + 1
    } else {
        lo
    })
}

fuzz_target!(|v: [i32; 4]| {
    let [a, b, c, d] = v;
    let (fa, fb) = (Fixed::from_bits(a), Fixed::from_bits(b));
    let (wa, wb, wc, wd) = (i128::from(a), i128::from(b), i128::from(c), i128::from(d));
    assert_eq!((fa + fb).to_bits(), clamp(wa + wb), "{a} + {b}");
    assert_eq!((fa - fb).to_bits(), clamp(wa - wb), "{a} - {b}");
    assert_eq!((-fa).to_bits(), clamp(-wa), "-{a}");
    assert_eq!((fa * fb).to_bits(), round_shift(wa * wb), "{a} * {b}");
    assert_eq!((fa / fb).to_bits(), div_reference(wa, wb), "{a} / {b}");
    assert_eq!(fa.sqrt().to_bits(), sqrt_reference(wa), "sqrt {a}");
    assert_eq!(fa.is_finite(), a != i32::MIN && a != i32::MAX);
    let (p, q) = (
        FixedVec2::new(fa, fb),
        FixedVec2::new(Fixed::from_bits(c), Fixed::from_bits(d)),
    );
    assert_eq!(p.dot(q).to_bits(), round_shift(wa * wc + wb * wd), "dot");
    assert_eq!(
        p.perp_dot(q).to_bits(),
        round_shift(wa * wd - wb * wc),
        "perp_dot"
    );
    // Whole numbers of 2^-20 below 2^24 survive a trip through f32.
    if a.unsigned_abs() < 1 << 24 {
        assert_eq!(Fixed::from_f32(fa.to_f32()).to_bits(), a);
    }
    let _ = (
        p + q,
        p - q,
        p * fa,
        p / fb,
        -p,
        p.length(),
        corral_core::clamp_to_unit_disk(p),
    );
});
