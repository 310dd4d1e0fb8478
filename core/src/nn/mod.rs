//! Actor inference: an MLP read in place from the bytes of its versioned
//! file format, in f32 or integer-only int8, the int8 arithmetic, and the
//! boards' actor partitions.

pub(crate) mod actor;
pub(crate) mod format;
pub(crate) mod partition;
pub(crate) mod quant;
