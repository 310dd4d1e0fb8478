//! What a recording holds: the episodes, step by step, with who played
//! them and how they were scored, and the topics they are written on.

use crate::scenario_file::NamedScenario;
use corral_core::Vec2;

/// The scene topic (`foxglove.SceneUpdate`).
pub const SCENE_TOPIC: &str = "/scene";
/// Positions and capture flags per step.
pub const STATE_TOPIC: &str = "/state";
/// The pursuers' commands per step.
pub const ACTIONS_TOPIC: &str = "/actions";
/// Reward components per step.
pub const REWARD_TOPIC: &str = "/reward";
/// Name of the metadata record describing the recording.
pub const METADATA_NAME: &str = "corral.recording";
/// Positions a trail keeps: enough to see the approach, and it keeps every
/// scene message (which repeats the trail) bounded.
pub(super) const TRAIL: usize = 25;
/// Steps of pause between recorded episodes on the timeline.
pub(super) const EPISODE_GAP: u64 = 10;

/// One step of an episode: the state after it, and what led there.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Pursuer positions.
    pub pursuers: Vec<Vec2>,
    /// Evader positions.
    pub evaders: Vec<Vec2>,
    /// Whether each evader has been captured.
    pub captured: Vec<bool>,
    /// The commands of the step that led here (empty at step 0).
    pub actions: Vec<Vec2>,
    /// Component `c`'s value for pursuer `i` at `c * pursuers + i` (empty at
    /// step 0 and when no reward was recorded).
    pub rewards: Vec<f32>,
}

/// One recorded episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeLog {
    /// Seed it was played with.
    pub seed: u64,
    /// Step 0 (the start) to the last step.
    pub frames: Vec<Frame>,
}

impl EpisodeLog {
    /// Steps played.
    #[must_use]
    pub fn steps(&self) -> usize {
        self.frames.len().saturating_sub(1)
    }

    /// Evaders captured by the end.
    #[must_use]
    pub fn captures(&self) -> usize {
        self.frames
            .last()
            .map_or(0, |f| f.captured.iter().filter(|c| **c).count())
    }

    /// Whether every evader was captured.
    #[must_use]
    pub fn success(&self) -> bool {
        self.frames
            .last()
            .is_some_and(|f| f.captured.iter().all(|c| *c))
    }
}

/// What was played, by whom, scored how.
#[derive(Clone, Debug, PartialEq)]
pub struct About {
    /// Who flew the pursuers: `greedy pursuit` or the actor file(s).
    pub actor: String,
    /// The reward whose components are logged: `expert`, a file, or `none`.
    pub reward: String,
    /// The reward program's source, empty for built-in rewards.
    pub reward_program: String,
    /// Component names, in the order of [`Frame::rewards`].
    pub components: Vec<String>,
}

/// A set of recorded episodes of one scenario.
#[derive(Clone, Debug)]
pub struct Recording {
    /// The scenario, with the name and TOML it was loaded from.
    pub scenario: NamedScenario,
    /// Policy and reward.
    pub about: About,
    /// The episodes, in the order played.
    pub episodes: Vec<EpisodeLog>,
}
