//! What the designer is given and gives back: the task, the parent with
//! its analysis, the retrieved knowledge, and a reply.

use corral_core::{BasePolicy, EvaderKind};
use corral_trainer::sim::eval::EvalResult;
use serde::{Deserialize, Serialize};

/// The game the reward is for.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Task {
    /// Scenario name (`3v1_greedy`, ...).
    pub scenario: String,
    /// Pursuers.
    pub pursuers: usize,
    /// Evaders.
    pub evaders: usize,
    /// Evader strategy.
    pub evader: EvaderKind,
    /// Obstacles in the arena.
    pub obstacles: usize,
    /// Capture radius.
    pub capture_radius: f32,
    /// Steps per episode.
    pub step_limit: usize,
    /// What the trained actors' outputs become (runs recorded before it:
    /// the command).
    #[serde(default)]
    pub actor: BasePolicy,
}

impl Task {
    /// The task of training actors of the form `actor` to play `named`.
    #[must_use]
    pub fn of(named: &corral_trainer::scenario_file::NamedScenario, actor: BasePolicy) -> Self {
        let sc = &named.scenario;
        let p = sc.params();
        Self {
            scenario: named.name.clone(),
            pursuers: sc.pursuers(),
            evaders: sc.evaders(),
            evader: p.evader,
            obstacles: sc.obstacles().len(),
            capture_radius: p.capture_radius,
            step_limit: p.step_limit,
            actor,
        }
    }

    /// What the reward trains, for prompts: the actors' form, and under a
    /// target choice why the reward should pay the team.
    #[must_use]
    pub fn learner(&self) -> &'static str {
        match self.actor {
            BasePolicy::None => {
                "Each pursuer's actor outputs its velocity command; it is trained with \
                 multi-agent reinforcement learning (MAPPO or MADDPG, one actor per pursuer or \
                 shared)."
            }
            BasePolicy::Greedy => {
                "Each pursuer's actor outputs a correction to greedy pursuit's command (a \
                 residual policy); it is trained with multi-agent reinforcement learning (MAPPO \
                 or MADDPG, one actor per pursuer or shared)."
            }
            BasePolicy::TargetChoice => {
                "Each pursuer's actor chooses which free evader its pursuer chases; the pursuer \
                 then flies at it at full speed, along the shortest route round any obstacle. \
                 The actors start as a copy of a planner that splits the team between the \
                 evaders, and MAPPO fine-tunes that choice with your reward. A term that pays \
                 each pursuer for closing on its nearest evader teaches every pursuer to chase \
                 the nearest one, which undoes the split: pay the team (captures, time, \
                 spacing) rather than each pursuer's distance."
            }
        }
    }

    /// One line for prompts and queries.
    pub fn describe(&self) -> String {
        format!(
            "{} pursuers against {} {} evader{} ({} obstacles); capture within {} in {} steps",
            self.pursuers,
            self.evaders,
            self.evader.name(),
            if self.evaders == 1 { "" } else { "s" },
            self.obstacles,
            self.capture_radius,
            self.step_limit
        )
    }
}

/// The best program so far and what became of it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Parent {
    /// Where it came from (`iter-01/cand-2`).
    pub label: String,
    /// Its source.
    pub source: String,
    /// Its genome, from designers that keep one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub genome: Option<serde_json::Value>,
    /// Its evaluation.
    pub eval: EvalResult,
    /// The analyzer's report on its training.
    pub analysis: Analysis,
}

/// A retrieved knowledge chunk as the designer sees it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Knowledge {
    /// Chunk id.
    pub id: String,
    /// Heading path.
    pub heading: String,
    /// Text.
    pub text: String,
}

/// A designer's answer.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Reply {
    /// The reply as written, program and all.
    pub text: String,
    /// Tokens sent (0 for designers without a model).
    pub prompt_tokens: u64,
    /// Tokens received.
    pub completion_tokens: u64,
    /// Served from a cache, at no cost.
    pub cached: bool,
    /// Of the tokens sent, those the server served from its prefix cache.
    #[serde(default)]
    pub cached_prompt_tokens: u64,
    /// The model stopped at its token limit: the reply is cut off.
    #[serde(default)]
    pub truncated: bool,
    /// The program's genome, from designers that evolve one (the offline
    /// designer); kept as `genome.json` beside the program.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub genome: Option<serde_json::Value>,
}

/// Below this F(r) a component rarely speaks to the learner.
pub const SPARSE: f64 = 0.05;

/// One component over training.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ComponentStats {
    /// Its name.
    pub name: String,
    /// Its sum per episode (over steps and pursuers), sampled evenly over training.
    pub samples: Vec<f64>,
    /// Largest, mean and smallest episode sum.
    pub max: f64,
    /// Mean episode sum.
    pub mean: f64,
    /// Smallest episode sum.
    pub min: f64,
    /// F(r): share of pursuer-steps at which it was non-zero.
    pub sparsity: f64,
    /// Its share of the summed magnitudes of all components.
    pub share: f64,
    /// Standard deviation of its episode sums over their mean magnitude.
    pub relative_std: f64,
}

/// The analyzer's report on one training run.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Analysis {
    /// Training episodes read.
    pub episodes: usize,
    /// Per component.
    pub components: Vec<ComponentStats>,
    /// F(r) of the total reward.
    pub total_sparsity: f64,
    /// Mean over episodes of the within-episode variance of the team's step reward (eq. 6).
    pub mean_variance: f64,
    /// Mean over episodes of the largest step-to-step change, in standard deviations.
    pub jump_ratio: f64,
    /// Success rate of the last fifth of training episodes.
    pub late_success: f64,
    /// The team's mean episode return, sampled over training.
    pub returns: Vec<f64>,
    /// What looks wrong, in words for the designer.
    pub flags: Vec<String>,
    /// Eq. 7 against the previous generation's best, once known.
    pub mse_vs_previous: Option<f64>,
}
