//! Corral's host side. For now it holds the demo: episodes of the core's game
//! played by the greedy pursuit baseline (paper eq. 9).

pub mod demo;
