//! Simulation on the host: many games stepped at once for training
//! (`batch`), one episode played with an observer (`rollout`), and whole
//! trials on fixed seeds for evaluation (`eval`).

pub mod batch;
pub mod eval;
pub mod rollout;
