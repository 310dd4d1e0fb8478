//! Simulation on the host: many games stepped at once for training
//! (`batch`) and whole trials on fixed seeds for evaluation (`eval`).

pub mod batch;
pub mod eval;
