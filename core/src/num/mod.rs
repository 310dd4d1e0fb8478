//! The numbers the game is written in: the scalar [`crate::Real`] and its
//! [`crate::Vector`] (f32 with glam's `Vec2`, or Q12.20 fixed point with the
//! `fixed` feature), the seeded generator, and the CRC-32 of actor files.
//! Nothing here depends on the rest of the crate.

pub(crate) mod crc32;
#[cfg(feature = "fixed")]
pub(crate) mod fixed;
pub(crate) mod real;
pub(crate) mod rng;
