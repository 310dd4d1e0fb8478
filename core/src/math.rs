//! Scalar helpers shared by the game. The step path uses only `+ - * /`,
//! comparisons and `sqrt` (correctly rounded in IEEE 754), so a step gives the
//! same bits on every platform and maps directly onto fixed point.

pub use glam::Vec2;

/// Square root, correctly rounded on every target (core has no `f32::sqrt`).
#[must_use]
pub fn sqrt(x: f32) -> f32 {
    libm::sqrtf(x)
}

/// Limits `v` to the closed unit disk, keeping its direction.
#[must_use]
pub fn clamp_to_unit_disk(v: Vec2) -> Vec2 {
    let len_sq = v.length_squared();
    if len_sq <= 1.0 {
        v
    } else if len_sq.is_finite() {
        v / sqrt(len_sq)
    } else {
        // So long that its square overflows: scale down first, keep the direction.
        let u = v / v.abs().max_element();
        u / sqrt(u.length_squared())
    }
}

/// `v` rotated by the angle whose cosine and sine are `rot.x` and `rot.y`.
#[must_use]
pub fn rotate(v: Vec2, rot: Vec2) -> Vec2 {
    Vec2::new(v.x * rot.x - v.y * rot.y, v.x * rot.y + v.y * rot.x)
}

/// `v` rotated by minus the angle of `rot` (the inverse of [`rotate`]).
#[must_use]
pub fn rotate_back(v: Vec2, rot: Vec2) -> Vec2 {
    Vec2::new(v.x * rot.x + v.y * rot.y, -v.x * rot.y + v.y * rot.x)
}

/// Unit vector of `v`, or `None` when `v` is (almost) zero or not finite.
#[must_use]
pub fn unit(v: Vec2) -> Option<Vec2> {
    let len_sq = v.length_squared();
    (len_sq > 1e-12 && len_sq.is_finite()).then(|| v / sqrt(len_sq))
}
