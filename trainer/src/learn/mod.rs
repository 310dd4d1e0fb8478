//! Learning, over the MLPs of [`crate::nn`]: the replay ring (`replay`), the one training loop behind the `Trainable` trait
//! (`run`), a run's settings and its entry point (`train`), the learners
//! MADDPG (`maddpg`) and MAPPO (`mappo`), the QMIX baseline (`qmix`), and
//! distillation of a teacher into an actor (`distill`).

mod check;
pub mod distill;
pub mod maddpg;
pub mod mappo;
pub mod qmix;
pub mod replay;
pub mod run;
pub mod train;
