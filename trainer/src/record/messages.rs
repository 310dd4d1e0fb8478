//! The JSON messages of the `/state`, `/actions` and `/reward` topics, and
//! their schemas.

use super::episode::{EpisodeLog, Frame};
use anyhow::{Result, ensure};
use corral_core::Vec2;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;

/// A pursuer's or evader's position, or a command.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct Xy {
    pub(super) x: f64,
    pub(super) y: f64,
}

impl Xy {
    /// A coordinate as written: four decimals are far below what a picture
    /// shows and keep the JSON short.
    pub(super) fn of(p: Vec2) -> Self {
        Self {
            x: q(p.x),
            y: q(p.y),
        }
    }
}

/// `/state`: positions and capture flags after a step.
#[derive(Serialize, Deserialize)]
pub(super) struct StateMessage {
    pub(super) episode: usize,
    pub(super) seed: u64,
    pub(super) step: usize,
    pub(super) pursuers: Vec<Xy>,
    pub(super) evaders: Vec<Xy>,
    pub(super) captured: Vec<bool>,
    pub(super) done: bool,
}

/// `/actions`: the commands that led to a step.
#[derive(Serialize, Deserialize)]
pub(super) struct ActionsMessage {
    pub(super) episode: usize,
    pub(super) step: usize,
    pub(super) pursuers: Vec<Xy>,
}

/// `/reward`: every component per pursuer (with each pursuer's total),
/// summed over the team, and the team's total. A value that is not finite
/// is written as null; reading needs only each pursuer's components, so a
/// total that overflowed does not make a recording unreadable.
#[derive(Serialize, Deserialize)]
pub(super) struct RewardMessage {
    pub(super) episode: usize,
    pub(super) step: usize,
    pub(super) total: Option<f64>,
    pub(super) components: BTreeMap<String, Option<f64>>,
    pub(super) pursuers: Vec<BTreeMap<String, Option<f64>>>,
}

pub(super) fn q(x: f32) -> f64 {
    (f64::from(x) * 1e4).round() / 1e4
}

/// A reward value as its shortest f32 spelling, not f64's long expansion
/// (serde_json writes a value that is not finite as null).
fn short(x: f32) -> f64 {
    x.to_string().parse::<f64>().unwrap_or(f64::NAN)
}

pub(super) fn state_message(k: usize, ep: &EpisodeLog, t: usize) -> StateMessage {
    let f = &ep.frames[t];
    StateMessage {
        episode: k,
        seed: ep.seed,
        step: t,
        pursuers: f.pursuers.iter().map(|p| Xy::of(*p)).collect(),
        evaders: f.evaders.iter().map(|p| Xy::of(*p)).collect(),
        captured: f.captured.clone(),
        done: t + 1 == ep.frames.len(),
    }
}

pub(super) fn actions_message(k: usize, t: usize, f: &Frame) -> ActionsMessage {
    ActionsMessage {
        episode: k,
        step: t,
        pursuers: f.actions.iter().map(|p| Xy::of(*p)).collect(),
    }
}

pub(super) fn reward_message(
    k: usize,
    t: usize,
    f: &Frame,
    names: &[String],
) -> Result<RewardMessage> {
    let n = f.actions.len();
    ensure!(
        f.rewards.len() == names.len() * n,
        "step {t} has {} reward values for {} components and {n} pursuers",
        f.rewards.len(),
        names.len()
    );
    let mut pursuers = Vec::with_capacity(n);
    let mut total = 0.0f32;
    for i in 0..n {
        let mut p = BTreeMap::new();
        let mut sum = 0.0f32;
        for (c, name) in names.iter().enumerate() {
            let v = f.rewards[c * n + i];
            sum += v;
            p.insert(name.clone(), Some(short(v)));
        }
        p.insert("total".into(), Some(short(sum)));
        total += sum;
        pursuers.push(p);
    }
    let components = names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            (
                name.clone(),
                Some(short(f.rewards[c * n..(c + 1) * n].iter().sum())),
            )
        })
        .collect();
    Ok(RewardMessage {
        episode: k,
        step: t,
        total: Some(short(total)),
        components,
        pursuers,
    })
}

// JSON schemas of the messages, written here to match what is sent; the
// tests check every message against them and the scene against Foxglove's
// published schema.

pub(super) fn object(title: Option<&str>, fields: &[(&str, Value)]) -> Value {
    let props: Map<String, Value> = fields
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    let mut o = json!({
        "type": "object",
        "properties": props,
        "required": fields.iter().map(|(k, _)| *k).collect::<Vec<_>>(),
    });
    if let Some(t) = title {
        o["title"] = json!(t);
    }
    o
}

pub(super) fn array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

pub(super) fn num() -> Value {
    json!({"type": "number"})
}

pub(super) fn int() -> Value {
    json!({"type": "integer", "minimum": 0})
}

pub(super) fn nums(keys: &[&str]) -> Value {
    object(None, &keys.iter().map(|k| (*k, num())).collect::<Vec<_>>())
}

pub(super) fn state_schema() -> Value {
    let xy = nums(&["x", "y"]);
    object(
        Some("corral.State"),
        &[
            ("episode", int()),
            ("seed", int()),
            ("step", int()),
            ("pursuers", array(xy.clone())),
            ("evaders", array(xy)),
            ("captured", array(json!({"type": "boolean"}))),
            ("done", json!({"type": "boolean"})),
        ],
    )
}

pub(super) fn actions_schema() -> Value {
    object(
        Some("corral.Actions"),
        &[
            ("episode", int()),
            ("step", int()),
            ("pursuers", array(nums(&["x", "y"]))),
        ],
    )
}

pub(super) fn reward_schema(names: &[String]) -> Value {
    let keys: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut per = keys.clone();
    per.push("total");
    object(
        Some("corral.Reward"),
        &[
            ("episode", int()),
            ("step", int()),
            ("total", num()),
            ("components", nums(&keys)),
            ("pursuers", array(nums(&per))),
        ],
    )
}
