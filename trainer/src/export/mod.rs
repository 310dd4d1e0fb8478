//! Trained actors written in the core's actor format, as f32 files here and
//! as int8 files calibrated on played episodes (`quantize`).

use crate::nn::Mlp;
use anyhow::Result;
use corral_core::{
    Actor, ActorMeta, BasePolicy, Init, LayerSpec, ObservationLayout, Scenario, ScenarioSummary,
    encoded_len, write_actor,
};

pub mod quantize;

/// Encodes `mlp` as an actor file for `scenario`; `agent` is `None` for an
/// actor shared by the team, `base` what its output corrects, `init` how
/// its weights started.
pub fn actor_bytes(
    mlp: &Mlp,
    scenario: &Scenario,
    agent: Option<u8>,
    base: BasePolicy,
    init: Init,
    run_id: u64,
) -> Result<Vec<u8>> {
    let specs: Vec<LayerSpec<'_>> = (0..mlp.activations().len())
        .map(|k| {
            let (w, b) = mlp.layer_offsets(k);
            let (inputs, outputs) = (mlp.sizes()[k], mlp.sizes()[k + 1]);
            LayerSpec {
                inputs,
                outputs,
                activation: mlp.activations()[k],
                weights: &mlp.params[w..b],
                biases: &mlp.params[b..b + outputs],
            }
        })
        .collect();
    let meta = ActorMeta {
        layout: ObservationLayout::for_scenario(scenario),
        agent,
        scenario: ScenarioSummary::of(scenario),
        run_id,
        base,
        init,
    };
    let mut blob = vec![0u8; encoded_len(&meta, &specs)];
    write_actor(&meta, &specs, &mut blob)
        .map_err(|e| anyhow::anyhow!("exporting the actor: {e}"))?;
    Ok(blob)
}

/// The actors of a trained team: one shared by every pursuer, or one per
/// pursuer in pursuer order; whichever learner trained them.
#[derive(Clone, Debug, PartialEq)]
pub struct Team {
    actors: Vec<Mlp>,
    init: Init,
}

impl Team {
    /// A team of these actors (at least one), started from scratch.
    pub fn new(actors: Vec<Mlp>) -> Result<Self> {
        anyhow::ensure!(!actors.is_empty(), "a team needs at least one actor");
        Ok(Self {
            actors,
            init: Init::Scratch,
        })
    }

    /// A team whose pursuers share `actor`, started from scratch.
    pub fn shared(actor: Mlp) -> Self {
        Self {
            actors: vec![actor],
            init: Init::Scratch,
        }
    }

    /// The same team, its actor files saying how its weights started.
    #[must_use]
    pub fn started_from(self, init: Init) -> Self {
        Self { init, ..self }
    }

    /// Actor `i` (the shared one is actor 0).
    pub fn actor(&self, i: usize) -> &Mlp {
        &self.actors[i.min(self.actors.len() - 1)]
    }

    /// Actors in the team: 1 when shared.
    pub fn actor_count(&self) -> usize {
        self.actors.len()
    }

    /// The team's actor files; `base` is what their outputs correct.
    pub fn bytes(
        &self,
        scenario: &Scenario,
        base: BasePolicy,
        run_id: u64,
    ) -> Result<Vec<Vec<u8>>> {
        let shared = self.actors.len() == 1;
        self.actors
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let agent = (!shared).then_some(i as u8);
                actor_bytes(a, scenario, agent, base, self.init, run_id)
            })
            .collect()
    }
}

/// Reads back what [`Team::bytes`] wrote, so the team is played as the
/// core will play it.
pub fn parse_team(blobs: &[Vec<u8>]) -> Result<Vec<Actor<'_>>> {
    blobs
        .iter()
        .map(|b| Actor::parse(b))
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("re-reading an exported actor: {e}"))
}
