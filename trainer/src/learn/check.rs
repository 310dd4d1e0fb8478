//! The checks the learners' settings share: each is (holds, field, why),
//! and a config names the first that does not hold.

/// A check: whether it holds, the field, and why it does not.
pub(crate) type Check = (bool, &'static str, &'static str);

/// `x` is finite and above zero.
pub(crate) fn positive(x: f32, field: &'static str) -> Check {
    (x.is_finite() && x > 0.0, field, "must be positive")
}

/// `x` is finite and not below zero.
pub(crate) fn non_negative(x: f32, field: &'static str) -> Check {
    (x.is_finite() && x >= 0.0, field, "must be zero or positive")
}

/// `x` is in (0, 1]: a factor that shrinks or keeps, never zeroes.
pub(crate) fn decay(x: f32, field: &'static str) -> Check {
    (x > 0.0 && x <= 1.0, field, "must be in (0, 1]")
}

/// `x` is in [0, 1].
pub(crate) fn unit(x: f32, field: &'static str) -> Check {
    ((0.0..=1.0).contains(&x), field, "must be in [0, 1]")
}

/// A layer width from 1 to 1024.
pub(crate) fn width(w: usize, field: &'static str) -> Check {
    ((1..=1024).contains(&w), field, "must be between 1 and 1024")
}

/// The first check of `checks` that does not hold, as (field, why).
pub(crate) fn first_failed(checks: &[Check]) -> Option<(&'static str, &'static str)> {
    checks
        .iter()
        .find(|(ok, _, _)| !ok)
        .map(|(_, field, why)| (*field, *why))
}
