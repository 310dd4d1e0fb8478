//! The actor file format: a little-endian blob that firmware can
//! `include_bytes!` and run in place, version 1 with f32 layers and version 2
//! with int8 layers. `header.rs` has the layout of the whole file, `f32.rs`
//! and `int8.rs` each version's layers, and `file.rs` parses and writes
//! whole files.

pub(crate) mod f32;
pub(crate) mod file;
pub(crate) mod header;
pub(crate) mod int8;
