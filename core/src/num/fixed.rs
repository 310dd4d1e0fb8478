//! Q12.20 fixed point for pursuers without an FPU (the `fixed` feature).
//!
//! 20 fraction bits resolve 1e-6 arena units, a thousandth of the smallest
//! length the game cares about (a 0.035-unit evader step squared is 1.2e-3),
//! and 12 integer bits hold squared distances in arenas up to 32 units on a
//! side. Every operation saturates instead of wrapping or panicking, and a
//! saturated value counts as "not finite", which is what the game's checks
//! already ask of f32. Products and quotients round to nearest, so errors do
//! not drift one way over an episode.

use super::real::{Real, Vec2, Vector};
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

const FRAC: u32 = 20;
const ONE_BITS: i32 = 1 << FRAC;

/// A Q12.20 fixed-point number: an `i32` counting 2^-20 units.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Fixed(i32);

impl Fixed {
    /// The value whose raw representation is `bits` (the value times 2^20).
    #[must_use]
    pub const fn from_bits(bits: i32) -> Self {
        Self(bits)
    }

    /// The raw representation: the value times 2^20.
    #[must_use]
    pub const fn to_bits(self) -> i32 {
        self.0
    }

    fn saturate(wide: i64) -> Self {
        Self(wide.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32)
    }
}

/// `n / d` rounded to nearest, ties away from zero; `d` is not zero.
fn div_round(n: i64, d: i64) -> i64 {
    let (q, r) = (n / d, n % d);
    if 2 * r.unsigned_abs() >= d.unsigned_abs() {
        q + if (n < 0) == (d < 0) { 1 } else { -1 }
    } else {
        q
    }
}

impl Add for Fixed {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self(self.0.saturating_add(o.0))
    }
}

impl Sub for Fixed {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self(self.0.saturating_sub(o.0))
    }
}

impl Mul for Fixed {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let wide = i64::from(self.0) * i64::from(o.0);
        // Round half up, then drop the extra fraction bits.
        Self::saturate((wide + (1 << (FRAC - 1))) >> FRAC)
    }
}

impl Div for Fixed {
    type Output = Self;
    /// Division by zero saturates towards the numerator's sign (0 / 0 is 0),
    /// as f32 gives an infinity.
    fn div(self, o: Self) -> Self {
        if o.0 == 0 {
            return Self(match self.0.signum() {
                1 => i32::MAX,
                -1 => i32::MIN,
                _ => 0,
            });
        }
        Self::saturate(div_round(i64::from(self.0) << FRAC, i64::from(o.0)))
    }
}

impl Neg for Fixed {
    type Output = Self;
    fn neg(self) -> Self {
        Self(self.0.saturating_neg())
    }
}

impl AddAssign for Fixed {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl SubAssign for Fixed {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl MulAssign for Fixed {
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}

impl Real for Fixed {
    type Vec = FixedVec2;
    const ZERO: Self = Self(0);
    const ONE: Self = Self(ONE_BITS);
    const INFINITY: Self = Self(i32::MAX);
    const RANGE: f32 = 2047.0;

    fn from_f32(x: f32) -> Self {
        // `as` saturates and sends NaN to 0.
        Self(libm::roundf(x * ONE_BITS as f32) as i32)
    }

    fn to_f32(self) -> f32 {
        self.0 as f32 / ONE_BITS as f32
    }

    fn sqrt(self) -> Self {
        if self.0 <= 0 {
            return Self(0);
        }
        // sqrt(v * 2^20) * 2^10 = sqrt(v * 2^40): the root of the raw bits
        // shifted up by 20 is the raw root. Round to nearest.
        let wide = (self.0 as u64) << FRAC;
        let root = wide.isqrt();
        let up = u64::from(wide - root * root > root);
        Self((root + up) as i32)
    }

    fn is_finite(self) -> bool {
        self.0 != i32::MAX && self.0 != i32::MIN
    }

    fn signum(self) -> Self {
        // f32::signum(0.0) is 1; keep the same answer.
        if self.0 < 0 { -Self::ONE } else { Self::ONE }
    }
}

/// A 2-D vector of [`Fixed`] values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct FixedVec2 {
    /// x.
    pub x: Fixed,
    /// y.
    pub y: Fixed,
}

impl Add for FixedVec2 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for FixedVec2 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}

impl Neg for FixedVec2 {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y)
    }
}

impl Mul for FixedVec2 {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self::new(self.x * o.x, self.y * o.y)
    }
}

impl Mul<Fixed> for FixedVec2 {
    type Output = Self;
    fn mul(self, s: Fixed) -> Self {
        Self::new(self.x * s, self.y * s)
    }
}

impl Div<Fixed> for FixedVec2 {
    type Output = Self;
    fn div(self, s: Fixed) -> Self {
        Self::new(self.x / s, self.y / s)
    }
}

impl AddAssign for FixedVec2 {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl SubAssign for FixedVec2 {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl MulAssign<Fixed> for FixedVec2 {
    fn mul_assign(&mut self, s: Fixed) {
        *self = *self * s;
    }
}

impl Vector for FixedVec2 {
    type Scalar = Fixed;
    const ZERO: Self = Self {
        x: Fixed(0),
        y: Fixed(0),
    };
    const X: Self = Self {
        x: Fixed(ONE_BITS),
        y: Fixed(0),
    };

    fn new(x: Fixed, y: Fixed) -> Self {
        Self { x, y }
    }

    fn x(self) -> Fixed {
        self.x
    }

    fn y(self) -> Fixed {
        self.y
    }

    // One rounding instead of two for a sum of products (the game's dot
    // products and cross products are its most frequent operations).
    // Each product fits an i64 but two of them may not (found by the
    // fixed_point fuzz target: (MIN, MIN) . (MIN, MIN) is 2^63): the sums
    // saturate, which only ever happens far beyond what the i32 result
    // can hold, so the saturated answer is the same.
    fn dot(self, o: Self) -> Fixed {
        let wide = (i64::from(self.x.0) * i64::from(o.x.0))
            .saturating_add(i64::from(self.y.0) * i64::from(o.y.0));
        Fixed::saturate(wide.saturating_add(1 << (FRAC - 1)) >> FRAC)
    }

    fn perp_dot(self, o: Self) -> Fixed {
        let wide = (i64::from(self.x.0) * i64::from(o.y.0))
            .saturating_sub(i64::from(self.y.0) * i64::from(o.x.0));
        Fixed::saturate(wide.saturating_add(1 << (FRAC - 1)) >> FRAC)
    }
}

impl From<FixedVec2> for Vec2 {
    fn from(v: FixedVec2) -> Self {
        v.to_vec2()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(x: f32) -> Fixed {
        Fixed::from_f32(x)
    }

    #[test]
    fn arithmetic_rounds_to_nearest() {
        assert_eq!((f(1.5) * f(2.0)).to_f32(), 3.0);
        assert_eq!((f(-1.5) * f(2.0)).to_f32(), -3.0);
        assert_eq!((f(1.0) / f(3.0)).to_bits(), 349_525); // 2^20 / 3 = 349525.33
        assert_eq!((f(2.0) / f(3.0)).to_bits(), 699_051); // 699050.67
        assert_eq!((f(-2.0) / f(3.0)).to_bits(), -699_051);
        // Half a unit of the last place: ties go up for products.
        let half_ulp = Fixed::from_bits(1) * Fixed::from_bits(1 << 19);
        assert_eq!(half_ulp.to_bits(), 1);
    }

    #[test]
    fn square_roots_are_exact_or_nearest() {
        assert_eq!(f(4.0).sqrt(), f(2.0));
        assert_eq!(f(0.25).sqrt(), f(0.5));
        assert_eq!(f(-1.0).sqrt(), Fixed::ZERO);
        let r = f(2.0).sqrt().to_f32();
        assert!((r - core::f32::consts::SQRT_2).abs() < 1e-6, "{r}");
        for bits in [1, 2, 3, 1000, 1 << 20, i32::MAX] {
            let x = Fixed::from_bits(bits);
            let exact = (f64::from(bits) / f64::from(ONE_BITS)).sqrt();
            let got = f64::from(x.sqrt().to_bits()) / f64::from(ONE_BITS);
            assert!((got - exact).abs() <= 0.5 / f64::from(ONE_BITS), "{bits}");
        }
    }

    #[test]
    fn overflow_and_division_by_zero_saturate_and_count_as_not_finite() {
        let big = f(2000.0);
        assert_eq!(big * big, Fixed::INFINITY);
        assert!(!(big * big).is_finite());
        assert!(!(-big * big).is_finite());
        assert_eq!(f(1.0) / Fixed::ZERO, Fixed::INFINITY);
        assert_eq!((-f(1.0) / Fixed::ZERO).to_bits(), i32::MIN);
        assert_eq!(Fixed::ZERO / Fixed::ZERO, Fixed::ZERO);
        assert_eq!(f(f32::NAN), Fixed::ZERO);
        assert!(!f(1e9).is_finite());
        assert_eq!(-Fixed::from_bits(i32::MIN), Fixed::INFINITY);
    }

    #[test]
    fn vectors_round_once_per_dot_product() {
        let a = FixedVec2::from_vec2(Vec2::new(0.3, -0.7));
        let b = FixedVec2::from_vec2(Vec2::new(0.11, 0.5));
        let exact = 0.3 * 0.11 - 0.7 * 0.5;
        assert!((a.dot(b).to_f32() - exact).abs() < 2e-6);
        assert!((a.perp_dot(b).to_f32() - (0.3 * 0.5 + 0.7 * 0.11)).abs() < 2e-6);
        let n = FixedVec2::from_vec2(Vec2::new(3.0, 4.0)).normalize();
        assert!((n.to_vec2() - Vec2::new(0.6, 0.8)).length() < 2e-6);
    }
}
