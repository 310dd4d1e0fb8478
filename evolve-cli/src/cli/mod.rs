//! The commands' arguments, one module per family, and the glue they share:
//! the evader, learner and base-policy flags, the scenario flags and TOML
//! settings files.

pub mod demo;
pub mod eval;
pub mod evolve;
pub mod executor;
pub mod experiment;
pub mod inspect;
pub mod knowledge;
pub mod report;
pub mod reward;
pub mod scenario;
pub mod train;

use anyhow::{Context, Result};
use clap::ValueEnum;
use corral_core::{BasePolicy, EvaderKind};
use corral_trainer::learn::distill::Init;
use corral_trainer::learn::train::{Learner, TrainConfig};
use corral_trainer::scenario_file::{self, NamedScenario};
use serde::Serialize;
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

/// The learner (`--algo`), as clap reads it.
#[derive(Clone, Copy, ValueEnum)]
pub enum LearnerArg {
    Maddpg,
    Mappo,
}

impl From<LearnerArg> for Learner {
    fn from(a: LearnerArg) -> Self {
        match a {
            LearnerArg::Maddpg => Learner::Maddpg,
            LearnerArg::Mappo => Learner::Mappo,
        }
    }
}

/// What turns trained actors' outputs into a command (`--base`): `greedy`
/// trains a residual policy on greedy pursuit, `target-choice` an actor
/// that only chooses which evader its pursuer chases.
#[derive(Clone, Copy, ValueEnum)]
pub enum Base {
    None,
    Greedy,
    TargetChoice,
}

impl From<Base> for BasePolicy {
    fn from(b: Base) -> Self {
        match b {
            Base::None => BasePolicy::None,
            Base::Greedy => BasePolicy::Greedy,
            Base::TargetChoice => BasePolicy::TargetChoice,
        }
    }
}

/// How trained actors start (`--init`): `teacher` distils the scenario's
/// teacher into the actor first (DAgger), then fine-tunes it.
#[derive(Clone, Copy, ValueEnum)]
pub enum InitArg {
    Scratch,
    Teacher,
}

/// The learner flags over a training config. `--init teacher` leaves the
/// base policy to the game (the form measured best there,
/// `TrainConfig::base_for`) unless `--base` sets it (`greedy` the config's
/// check refuses by name); without `--init`, `--base greedy` implies
/// `--init scratch`.
pub fn set_learner(
    cfg: &mut TrainConfig,
    algo: Option<LearnerArg>,
    base: Option<Base>,
    init: Option<InitArg>,
) {
    if let Some(i) = init {
        cfg.init = match i {
            InitArg::Scratch => Init::Scratch,
            InitArg::Teacher => Init::Teacher,
        };
        if cfg.init == Init::Teacher {
            cfg.base = None;
        }
    } else if matches!(base, Some(Base::Greedy)) {
        // A distilled student commands the pursuer, so asking for a
        // residual policy asks for a start from scratch.
        cfg.init = Init::Scratch;
    }
    if let Some(b) = base {
        cfg.base = Some(b.into());
    }
    if let Some(a) = algo {
        cfg.algo = a.into();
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

/// A settings file, read over today's defaults: a field it leaves out has
/// `T::default()`'s value, even where a record (manifest) without that field
/// means what an older version did (a learner left out of a manifest is
/// MADDPG, of a settings file MAPPO). `what` names it in parse errors
/// (`training config`).
pub fn load_toml<T: DeserializeOwned + Serialize + Default>(path: &Path, what: &str) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let context = || format!("reading {what} {}", path.display());
    // Parsed as it stands first, for errors that point into the file.
    toml::from_str::<T>(&text).with_context(context)?;
    let mut over: toml::Table = toml::from_str(&text).with_context(context)?;
    // A key under its old name would sit beside the default under the new.
    for (old, new) in OLD_NAMES {
        if let Some(v) = over.remove(old) {
            over.insert(new.into(), v);
        }
    }
    let mut merged = toml::Table::try_from(T::default()).context("serializing the defaults")?;
    merge(&mut merged, over);
    T::deserialize(merged).with_context(context)
}

/// Settings files' keys that were renamed, old name first; serde reads
/// both (its aliases), and `load_toml` lays the old one over the new.
const OLD_NAMES: [(&str, &str); 2] = [("iterations", "generations"), ("replay", "recorded")];

/// Lays `over` onto `base`, table by table.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use corral_evolve::run_dir::evolve::EvolveConfig;
    use corral_trainer::learn::train::TrainConfig;

    fn file(text: &str) -> tempfile::NamedTempFile {
        let f = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(f.path(), text).unwrap();
        f
    }

    #[test]
    fn a_settings_file_fills_in_todays_learner_and_a_record_the_old_one() {
        let f = file("env_steps = 5000\n[maddpg]\nbatch = 32\n");
        let cfg: TrainConfig = load_toml(f.path(), "training config").unwrap();
        assert_eq!(
            (cfg.algo, cfg.base, cfg.init),
            (Learner::Mappo, None, Init::Teacher)
        );
        // Left out, the base policy is each game's: a target choice only
        // where several greedy evaders are to be split.
        let game = |name: &str, evader| {
            corral_trainer::scenario_file::load(name, Some(evader))
                .unwrap()
                .scenario
        };
        let forms = [
            ("3v1", EvaderKind::Greedy, BasePolicy::None),
            ("4v2", EvaderKind::Greedy, BasePolicy::TargetChoice),
            (
                "4v2-corridors",
                EvaderKind::Greedy,
                BasePolicy::TargetChoice,
            ),
            ("4v2", EvaderKind::Nonlinear, BasePolicy::None),
        ];
        for (name, evader, base) in forms {
            assert_eq!(cfg.base_for(&game(name, evader)), base, "{name} {evader:?}");
        }
        let maddpg = TrainConfig {
            algo: Learner::Maddpg,
            ..cfg.clone()
        };
        assert_eq!(
            maddpg.base_for(&game("4v2", EvaderKind::Greedy)),
            BasePolicy::None
        );
        assert_eq!((cfg.env_steps, cfg.maddpg.batch), (5000, 32));
        assert_eq!(cfg.maddpg.hidden, TrainConfig::default().maddpg.hidden);
        // Every base policy is spelled in settings as on the command line.
        for b in BasePolicy::ALL {
            let f = file(&format!("base = \"{}\"\n", b.name()));
            let cfg: TrainConfig = load_toml(f.path(), "training config").unwrap();
            assert_eq!(cfg.base, Some(b));
        }

        let f = file("generations = 2\n[train]\nseed = 7\n[train.mappo]\nenvs = 8\n");
        let cfg: EvolveConfig = load_toml(f.path(), "evolve config").unwrap();
        assert_eq!((cfg.generations, cfg.train.seed), (2, 7));
        assert_eq!((cfg.train.algo, cfg.train.mappo.envs), (Learner::Mappo, 8));
        // The old names, in files written before they changed.
        let f = file("iterations = 3\nreplay = \"runs/old\"\n");
        let cfg: EvolveConfig = load_toml(f.path(), "evolve config").unwrap();
        assert_eq!(cfg.generations, 3);
        assert_eq!(cfg.recorded, Some("runs/old".into()));

        // A manifest written before the learner was recorded.
        let mut old = serde_json::to_value(TrainConfig::default()).unwrap();
        let fields = old.as_object_mut().unwrap();
        fields.remove("algo");
        fields.remove("base");
        fields.remove("init");
        let cfg: TrainConfig = serde_json::from_value(old).unwrap();
        assert_eq!(
            (
                cfg.algo,
                cfg.base_for(&game("4v2", EvaderKind::Greedy)),
                cfg.init
            ),
            (Learner::Maddpg, BasePolicy::None, Init::Scratch)
        );

        let f = file("env_steps = 5000\nlearner = \"ppo\"\n");
        let err = format!(
            "{:#}",
            load_toml::<TrainConfig>(f.path(), "training config").unwrap_err()
        );
        assert!(
            err.contains("training config") && err.contains("learner"),
            "{err}"
        );
        assert!(err.contains("line 2"), "{err}");
    }
}
