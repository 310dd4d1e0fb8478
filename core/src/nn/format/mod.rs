//! The actor file format: a little-endian blob that firmware can
//! `include_bytes!` and run in place: f32 or int8 layers (versions 1 and 2),
//! either of them on a base policy (version 3), wide int8 layers (version 4).
//! `header.rs` has the layout of the whole file, `f32.rs`, `int8.rs` and
//! `wide.rs` each weight type's layers, and
//! `file.rs` parses and writes whole files.

pub(crate) mod f32;
pub(crate) mod file;
pub(crate) mod header;
pub(crate) mod int8;
pub(crate) mod wide;
