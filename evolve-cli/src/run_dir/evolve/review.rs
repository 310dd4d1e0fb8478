//! A review's record: each step's verdict, the incentive test's returns,
//! and whether the program may train.

use serde::{Deserialize, Serialize};

/// The three steps of the review (the paper's Section III-C).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReviewStep {
    /// Syntax and the reward contract.
    Format,
    /// Game-specific information the program ignores.
    Game,
    /// A misunderstood task: what the program pays for.
    Task,
}

impl ReviewStep {
    /// The three, in order.
    pub const ALL: [Self; 3] = [Self::Format, Self::Game, Self::Task];

    /// `step 2 (the game)`.
    #[must_use]
    pub fn title(self) -> &'static str {
        match self {
            Self::Format => "step 1 (format)",
            Self::Game => "step 2 (the game)",
            Self::Task => "step 3 (the task)",
        }
    }
}

/// One step's outcome.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepVerdict {
    /// Which step.
    pub step: ReviewStep,
    /// Whether the program passes it.
    pub passed: bool,
    /// What was found, one sentence each (the reasons, when it fails).
    pub notes: Vec<String>,
    /// The components the failure is blamed on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub blamed: Vec<String>,
}

/// One non-capturing script against greedy pursuit from the same states.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScriptReturn {
    /// `ring`, `circle`, `shadow` or `still`.
    pub script: String,
    /// The team's discounted return for going on with the script to the
    /// step limit, mean over the branch points.
    pub hold: f64,
    /// The same for switching to greedy pursuit there, to capture.
    pub capture: f64,
    /// Both per component, in the program's order: (name, hold, capture).
    pub components: Vec<(String, f64, f64)>,
    /// Branch points compared: the start of the hover and two later steps
    /// of each game, where greedy pursuit went on to catch every evader.
    pub branches: usize,
}

/// The incentive test (step 3 of the offline review): discounted returns
/// for catching against those for not catching.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Incentive {
    /// The learner's discount.
    pub gamma: f64,
    /// The median step at which the scripts that close in (`ring`,
    /// `circle`, `shadow`) started hovering.
    pub hover_step: Option<usize>,
    /// Each non-capturing script.
    pub scripts: Vec<ScriptReturn>,
}

/// A reviewer's verdict on one program.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Review {
    /// `offline` or the model.
    pub reviewer: String,
    /// The program may train.
    pub passed: bool,
    /// The three steps.
    pub steps: Vec<StepVerdict>,
    /// The incentive test's returns (offline reviewer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub incentive: Option<Incentive>,
    /// The model's reply, as written (LLM reviewer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reply: Option<String>,
    /// Why there is no verdict: the model's review could not be read after
    /// its repairs, so the program trains unreviewed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unreadable: Option<String>,
}

impl Review {
    /// The failed steps' reasons, as the designer and the report read them.
    #[must_use]
    pub fn reasons(&self) -> String {
        self.steps
            .iter()
            .filter(|s| !s.passed)
            .map(|s| format!("{}: {}", s.step.title(), s.notes.join(" ")))
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// Every component a failed step blames, once each.
    #[must_use]
    pub fn blamed(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for b in self
            .steps
            .iter()
            .filter(|s| !s.passed)
            .flat_map(|s| &s.blamed)
        {
            if !out.contains(b) {
                out.push(b.clone());
            }
        }
        out
    }
}
