//! Learning: small MLPs with an explicit backward pass (`nn`), the replay
//! ring (`replay`), MADDPG (`maddpg`) and its training loop (`train`), and
//! the QMIX baseline's learner and loop (`qmix`).

pub mod maddpg;
pub mod nn;
pub mod qmix;
pub mod replay;
pub mod train;
