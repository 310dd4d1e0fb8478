//! The commands' arguments, one module per family, and the glue they share:
//! the evader, learner and base-policy flags, the scenario flags and TOML
//! settings files.

pub mod demo;
pub mod eval;
pub mod evolve;
pub mod experiment;
pub mod inspect;
pub mod knowledge;
pub mod report;
pub mod reward;
pub mod train;

use anyhow::{Context, Result};
use clap::ValueEnum;
use corral_core::{BasePolicy, EvaderKind};
use corral_trainer::learn::train::Algo;
use corral_trainer::scenario_file::{self, NamedScenario};
use serde::de::DeserializeOwned;
use std::path::Path;

// No doc comments on the variants: clap would print them as the values' help.
#[derive(Clone, Copy, ValueEnum)]
pub enum Evader {
    Greedy,
    Nonlinear,
}

impl From<Evader> for EvaderKind {
    fn from(e: Evader) -> Self {
        match e {
            Evader::Greedy => EvaderKind::Greedy,
            Evader::Nonlinear => EvaderKind::Nonlinear,
        }
    }
}

/// The learner (`--algo`).
#[derive(Clone, Copy, ValueEnum)]
pub enum AlgoArg {
    Maddpg,
    Mappo,
}

impl From<AlgoArg> for Algo {
    fn from(a: AlgoArg) -> Self {
        match a {
            AlgoArg::Maddpg => Algo::Maddpg,
            AlgoArg::Mappo => Algo::Mappo,
        }
    }
}

/// What trained actors' outputs correct (`--base`): `greedy` trains a
/// residual policy on greedy pursuit.
#[derive(Clone, Copy, ValueEnum)]
pub enum Base {
    None,
    Greedy,
}

impl From<Base> for BasePolicy {
    fn from(b: Base) -> Self {
        match b {
            Base::None => BasePolicy::None,
            Base::Greedy => BasePolicy::Greedy,
        }
    }
}

#[derive(clap::Args)]
pub struct ScenarioArgs {
    /// A preset (3v1, 4v2, 4v2-obstacles, ...) or a scenario TOML file.
    #[arg(long, default_value = "3v1")]
    scenario: String,
    /// Evader strategy, for the short preset names.
    #[arg(long, value_enum)]
    evader: Option<Evader>,
}

impl ScenarioArgs {
    pub fn load(&self) -> Result<NamedScenario> {
        scenario_file::load(&self.scenario, self.evader.map(Into::into))
    }
}

/// A settings file; `what` names it in parse errors (`training config`).
pub fn load_toml<T: DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("reading {what} {}", path.display()))
}
