//! Learning: small MLPs with an explicit backward pass (`nn`), the replay
//! ring (`replay`), the one training loop behind the `Learner` trait with
//! MADDPG's settings (`train`), MADDPG (`maddpg`) and the QMIX baseline
//! (`qmix`).

pub mod maddpg;
pub mod nn;
pub mod qmix;
pub mod replay;
pub mod train;
