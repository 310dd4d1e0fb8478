//! The scalar and vector the game is written in. Every game module names
//! [`Real`] and its [`Vector`], never a concrete float, so one implementation
//! serves `f32` (with glam's `Vec2`) and, with the `fixed` feature, the Q12.20
//! fixed point of [`crate::Fixed`] for MCUs without an FPU.
//!
//! The step path uses only `+ - * /`, comparisons and `sqrt`. In f32 these are
//! correctly rounded in IEEE 754 and in fixed point they are integer
//! arithmetic, so a step gives the same bits on every platform either way.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

pub use glam::Vec2;

/// A number the game can be played in.
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + 'static
{
    /// The 2-D vector of this scalar.
    type Vec: Vector<Scalar = Self>;
    /// Zero.
    const ZERO: Self;
    /// One.
    const ONE: Self;
    /// Larger than every finite value (f32's infinity, or the largest fixed value).
    const INFINITY: Self;
    /// Largest magnitude a value may reach before it stops being exact enough
    /// for the game (a squared length must stay below it).
    const RANGE: f32;

    /// The nearest value to `x` (saturating where `x` is out of range).
    fn from_f32(x: f32) -> Self;
    /// The value as an `f32` (exact for f32 itself).
    fn to_f32(self) -> f32;
    /// Square root (zero for negative input in fixed point, NaN in f32).
    #[must_use]
    fn sqrt(self) -> Self;
    /// Whether the value is a finite number (for fixed point: not saturated).
    fn is_finite(self) -> bool;
    /// `-1`, `0` or `1` by sign (`1` for f32's `+0`, as `f32::signum`).
    #[must_use]
    fn signum(self) -> Self;

    /// The smaller of two values.
    #[must_use]
    fn min(self, other: Self) -> Self {
        if other < self { other } else { self }
    }

    /// The larger of two values.
    #[must_use]
    fn max(self, other: Self) -> Self {
        if other > self { other } else { self }
    }

    /// `self` limited to `[lo, hi]`.
    #[must_use]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }
}

/// A 2-D vector over a [`Real`].
pub trait Vector:
    Copy
    + Debug
    + PartialEq
    + Add<Output = Self>
    + Sub<Output = Self>
    + Neg<Output = Self>
    + Mul<Output = Self>
    + Mul<Self::Scalar, Output = Self>
    + Div<Self::Scalar, Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign<Self::Scalar>
    + 'static
{
    /// The component type.
    type Scalar: Real<Vec = Self>;
    /// The zero vector.
    const ZERO: Self;
    /// The unit vector along x.
    const X: Self;

    /// A vector from its components.
    fn new(x: Self::Scalar, y: Self::Scalar) -> Self;
    /// The x component.
    fn x(self) -> Self::Scalar;
    /// The y component.
    fn y(self) -> Self::Scalar;

    /// Both components set to `v`.
    #[must_use]
    fn splat(v: Self::Scalar) -> Self {
        Self::new(v, v)
    }

    /// The nearest vector to an f32 one.
    #[must_use]
    fn from_vec2(v: Vec2) -> Self {
        Self::new(Self::Scalar::from_f32(v.x), Self::Scalar::from_f32(v.y))
    }

    /// The vector in f32.
    fn to_vec2(self) -> Vec2 {
        Vec2::new(self.x().to_f32(), self.y().to_f32())
    }

    /// Dot product.
    fn dot(self, o: Self) -> Self::Scalar {
        self.x() * o.x() + self.y() * o.y()
    }

    /// The 2-D cross product `x * o.y - y * o.x`.
    fn perp_dot(self, o: Self) -> Self::Scalar {
        self.x() * o.y() - self.y() * o.x()
    }

    /// Rotated by +90 degrees.
    #[must_use]
    fn perp(self) -> Self {
        Self::new(-self.y(), self.x())
    }

    /// Squared length.
    fn length_squared(self) -> Self::Scalar {
        self.dot(self)
    }

    /// Length.
    fn length(self) -> Self::Scalar {
        self.length_squared().sqrt()
    }

    /// The vector divided by its length (callers check it is not zero).
    #[must_use]
    fn normalize(self) -> Self {
        self * (Self::Scalar::ONE / self.length())
    }

    /// Component-wise absolute value.
    #[must_use]
    fn abs(self) -> Self {
        let a = |v: Self::Scalar| if v < Self::Scalar::ZERO { -v } else { v };
        Self::new(a(self.x()), a(self.y()))
    }

    /// Component-wise minimum.
    #[must_use]
    fn min(self, o: Self) -> Self {
        Self::new(self.x().min(o.x()), self.y().min(o.y()))
    }

    /// Component-wise maximum.
    #[must_use]
    fn max(self, o: Self) -> Self {
        Self::new(self.x().max(o.x()), self.y().max(o.y()))
    }

    /// Each component limited to the matching components of `lo` and `hi`.
    #[must_use]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }

    /// The larger component.
    fn max_element(self) -> Self::Scalar {
        self.x().max(self.y())
    }

    /// Whether both components are finite.
    fn is_finite(self) -> bool {
        self.x().is_finite() && self.y().is_finite()
    }

    /// Whether each component's magnitude is at most `bound`'s.
    fn within(self, bound: Self) -> bool {
        let a = self.abs();
        a.x() <= bound.x() && a.y() <= bound.y()
    }
}

impl Real for f32 {
    type Vec = Vec2;
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const INFINITY: Self = f32::INFINITY;
    const RANGE: f32 = f32::MAX;

    fn from_f32(x: f32) -> Self {
        x
    }

    fn to_f32(self) -> f32 {
        self
    }

    fn sqrt(self) -> Self {
        libm::sqrtf(self)
    }

    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }

    fn signum(self) -> Self {
        f32::signum(self)
    }

    // f32's own min/max: they also decide what a NaN does.
    fn min(self, other: Self) -> Self {
        f32::min(self, other)
    }

    fn max(self, other: Self) -> Self {
        f32::max(self, other)
    }

    fn clamp(self, lo: Self, hi: Self) -> Self {
        f32::clamp(self, lo, hi)
    }
}

// glam's own methods where they exist, so the f32 game keeps glam's exact
// arithmetic (its `normalize` multiplies by the reciprocal, say).
impl Vector for Vec2 {
    type Scalar = f32;
    const ZERO: Self = Vec2::ZERO;
    const X: Self = Vec2::X;

    fn new(x: f32, y: f32) -> Self {
        Vec2::new(x, y)
    }

    fn x(self) -> f32 {
        self.x
    }

    fn y(self) -> f32 {
        self.y
    }

    fn from_vec2(v: Vec2) -> Self {
        v
    }

    fn to_vec2(self) -> Vec2 {
        self
    }

    fn dot(self, o: Self) -> f32 {
        Vec2::dot(self, o)
    }

    fn perp_dot(self, o: Self) -> f32 {
        Vec2::perp_dot(self, o)
    }

    fn perp(self) -> Self {
        Vec2::perp(self)
    }

    fn length_squared(self) -> f32 {
        Vec2::length_squared(self)
    }

    fn length(self) -> f32 {
        Vec2::length(self)
    }

    fn normalize(self) -> Self {
        Vec2::normalize(self)
    }

    fn abs(self) -> Self {
        Vec2::abs(self)
    }

    fn min(self, o: Self) -> Self {
        Vec2::min(self, o)
    }

    fn max(self, o: Self) -> Self {
        Vec2::max(self, o)
    }

    fn clamp(self, lo: Self, hi: Self) -> Self {
        Vec2::clamp(self, lo, hi)
    }

    fn max_element(self) -> f32 {
        Vec2::max_element(self)
    }

    fn is_finite(self) -> bool {
        Vec2::is_finite(self)
    }
}

/// Square root, correctly rounded on every target (core has no `f32::sqrt`).
#[must_use]
pub fn sqrt(x: f32) -> f32 {
    libm::sqrtf(x)
}

/// Limits `v` to the closed unit disk, keeping its direction.
#[must_use]
pub fn clamp_to_unit_disk<V: Vector>(v: V) -> V {
    let len_sq = v.length_squared();
    if len_sq <= V::Scalar::ONE {
        v
    } else if len_sq.is_finite() {
        v / len_sq.sqrt()
    } else {
        // So long that its square overflows: scale down first, keep the direction.
        let u = v / v.abs().max_element();
        u / u.length_squared().sqrt()
    }
}

/// `v` rotated by the angle whose cosine and sine are `rot.x` and `rot.y`.
#[must_use]
pub fn rotate<V: Vector>(v: V, rot: V) -> V {
    V::new(
        v.x() * rot.x() - v.y() * rot.y(),
        v.x() * rot.y() + v.y() * rot.x(),
    )
}

/// `v` rotated by minus the angle of `rot` (the inverse of [`rotate`]).
#[must_use]
pub fn rotate_back<V: Vector>(v: V, rot: V) -> V {
    V::new(
        v.x() * rot.x() + v.y() * rot.y(),
        -v.x() * rot.y() + v.y() * rot.x(),
    )
}

/// Unit vector of `v`, or `None` when `v` is (almost) zero or not finite.
#[must_use]
pub fn unit<V: Vector>(v: V) -> Option<V> {
    let len_sq = v.length_squared();
    (len_sq > V::Scalar::from_f32(1e-12) && len_sq.is_finite()).then(|| v / len_sq.sqrt())
}
