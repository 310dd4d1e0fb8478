//! Recording: episodes played by a policy, with every step's positions,
//! actions and reward components, written as MCAP files that Foxglove opens
//! as they are, and read back (`corral replay`, the run report, Python).
//!
//! Topics, all JSON with a JSON schema:
//! - `/scene`: `foxglove.SceneUpdate`, the arena drawn top-down (z = 0):
//!   walls, obstacles, pursuers with their capture circles, evaders, trails.
//! - `/state`: positions and capture flags, for the Plot panel and readers.
//! - `/actions`: each pursuer's command.
//! - `/reward`: each component per pursuer, summed over the team, and the total.
//!
//! A metadata record `corral.recording` holds the scenario (its TOML), the
//! seeds, the actor, the reward and its program. Chunks are zstd-compressed:
//! the scene repeats the trails in every message, and zstd shrinks a file
//! about twelvefold (measured: 330 kB to 28 kB for two greedy-pursuit
//! episodes), worth its C library; lz4 is left out.

use crate::reward::{Reward, RewardInput};
use crate::scenario_file::{self, NamedScenario};
use crate::sim::eval;
use crate::sim::rollout::Policy;
use crate::sim::rollout::{self, Observer, Step};
use anyhow::{Context, Result, anyhow, bail, ensure};
use corral_core::{Game, Obstacle, Scenario, Vec2};
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;
use std::io::{Cursor, Seek, Write};
use std::path::Path;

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
const TRAIL: usize = 25;
/// Steps of pause between recorded episodes on the timeline.
const EPISODE_GAP: u64 = 10;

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

/// Logs an episode's frames, scoring each step with the reward if given.
struct Log<'a, 'r> {
    scenario: &'a Scenario,
    reward: Option<&'r mut dyn Reward>,
    values: Vec<f32>,
    frames: Vec<Frame>,
}

impl Observer for Log<'_, '_> {
    fn reset(&mut self, game: &Game<'_>) -> Result<()> {
        let s = game.state();
        self.frames.push(Frame {
            pursuers: s.pursuers().to_vec(),
            evaders: s.evaders().to_vec(),
            captured: s.captured().to_vec(),
            actions: Vec::new(),
            rewards: Vec::new(),
        });
        Ok(())
    }

    fn step(&mut self, step: &Step<'_>) -> Result<()> {
        let state = step.game.state();
        let mut rewards = Vec::new();
        if let Some(r) = self.reward.as_deref_mut() {
            self.values.fill(0.0);
            let input = RewardInput {
                scenario: self.scenario,
                state,
                info: step.info,
                actions: step.actions,
            };
            r.evaluate(&input, &mut self.values)
                .map_err(|e| anyhow!(e))?;
            rewards.clone_from(&self.values);
        }
        self.frames.push(Frame {
            pursuers: state.pursuers().to_vec(),
            evaders: state.evaders().to_vec(),
            captured: state.captured().to_vec(),
            actions: step.actions.to_vec(),
            rewards,
        });
        Ok(())
    }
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

impl Recording {
    /// Plays one episode per seed with `policy`, logging `reward`'s
    /// components if one is given (`about.components` is then set from it).
    pub fn play(
        scenario: &NamedScenario,
        policy: Policy<'_>,
        reward: Option<&mut dyn Reward>,
        seeds: &[u64],
        mut about: About,
    ) -> Result<Self> {
        let sc = &scenario.scenario;
        if let Policy::Actors(a) = policy {
            eval::check_actors(sc, a)?;
        }
        about.components = reward
            .as_ref()
            .map_or_else(Vec::new, |r| r.components().to_vec());
        let mut log = Log {
            scenario: sc,
            reward,
            values: vec![0.0; about.components.len() * sc.pursuers()],
            frames: Vec::new(),
        };
        let mut episodes = Vec::with_capacity(seeds.len());
        for &seed in seeds {
            rollout::play(sc, policy, seed, &mut log)
                .with_context(|| format!("recording the episode of seed {seed}"))?;
            let frames = std::mem::take(&mut log.frames);
            episodes.push(EpisodeLog { seed, frames });
        }
        Ok(Self {
            scenario: scenario.clone(),
            about,
            episodes,
        })
    }

    /// The MCAP file's bytes.
    pub fn to_mcap(&self) -> Result<Vec<u8>> {
        let mut out = Cursor::new(Vec::new());
        self.write(&mut out)?;
        Ok(out.into_inner())
    }

    /// Writes the MCAP file to `path`.
    pub fn write_file(&self, path: &Path) -> Result<()> {
        let bytes = self.to_mcap()?;
        std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
    }

    /// Writes the recording as MCAP to `w`.
    pub fn write<W: Write + Seek>(&self, w: W) -> Result<()> {
        let mut m = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            // One thread: zstd's output then does not depend on the machine.
            .compression_threads(0)
            .profile("")
            .create(w)?;
        let none = BTreeMap::new();
        let mut channel = |name: &str, topic: &str, schema: Value| -> Result<u16> {
            let id = m.add_schema(name, "jsonschema", schema.to_string().as_bytes())?;
            Ok(m.add_channel(id, topic, "json", &none)?)
        };
        let scene = channel("foxglove.SceneUpdate", SCENE_TOPIC, scene_schema())?;
        let state = channel("corral.State", STATE_TOPIC, state_schema())?;
        let actions = channel("corral.Actions", ACTIONS_TOPIC, actions_schema())?;
        let reward = (!self.about.components.is_empty())
            .then(|| {
                channel(
                    "corral.Reward",
                    REWARD_TOPIC,
                    reward_schema(&self.about.components),
                )
            })
            .transpose()?;
        m.write_metadata(&mcap::records::Metadata {
            name: METADATA_NAME.into(),
            metadata: self.metadata(),
        })?;
        let sc = &self.scenario.scenario;
        let dt_ns = (f64::from(sc.params().dt) * 1e9).round() as u64;
        let stride = sc.params().step_limit as u64 + 1 + EPISODE_GAP;
        let mut sequence = 0u32;
        for (k, ep) in self.episodes.iter().enumerate() {
            for (t, f) in ep.frames.iter().enumerate() {
                let time = (k as u64 * stride + t as u64) * dt_ns;
                let mut put = |channel_id: u16, v: Value| -> Result<()> {
                    sequence += 1;
                    let header = mcap::records::MessageHeader {
                        channel_id,
                        sequence,
                        log_time: time,
                        publish_time: time,
                    };
                    Ok(m.write_to_known_channel(&header, v.to_string().as_bytes())?)
                };
                put(scene, scene_update(sc, ep, t, time))?;
                put(state, state_message(k, ep, t))?;
                if t > 0 {
                    put(actions, actions_message(k, t, f))?;
                    if let Some(id) = reward {
                        put(id, reward_message(k, t, f, &self.about.components)?)?;
                    }
                }
            }
        }
        m.finish()?;
        Ok(())
    }

    fn metadata(&self) -> BTreeMap<String, String> {
        let a = &self.about;
        let seeds: Vec<u64> = self.episodes.iter().map(|e| e.seed).collect();
        [
            ("scenario", self.scenario.name.clone()),
            ("scenario_toml", self.scenario.source.clone()),
            ("seeds", json!(seeds).to_string()),
            ("actor", a.actor.clone()),
            ("reward", a.reward.clone()),
            ("reward_program", a.reward_program.clone()),
            ("components", json!(a.components).to_string()),
            ("corral_version", env!("CARGO_PKG_VERSION").to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    /// Reads a recording written by [`Recording::write`] back; `origin`
    /// names the input in errors.
    pub fn read(bytes: &[u8], origin: &str) -> Result<Self> {
        read(bytes).with_context(|| format!("{origin} is not a readable Corral recording"))
    }

    /// Reads the recording in `path`.
    pub fn read_file(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        Self::read(&bytes, &path.display().to_string())
    }
}

/// What every MCAP file starts and ends with.
const MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn read(bytes: &[u8]) -> Result<Recording> {
    // The two faults users meet most, named before the parser's own words.
    ensure!(
        bytes.starts_with(MAGIC),
        "not an MCAP file: it does not start with MCAP's magic bytes"
    );
    ensure!(
        bytes.len() > MAGIC.len() && bytes.ends_with(MAGIC),
        "the file is truncated: its {} bytes do not end with MCAP's closing magic bytes",
        bytes.len()
    );
    let mut meta = None;
    for record in mcap::read::LinearReader::new(bytes).context("not an MCAP file")? {
        if let mcap::records::Record::Metadata(m) = record.context("a damaged record")?
            && m.name == METADATA_NAME
        {
            meta = Some(m.metadata);
        }
    }
    let meta = meta.with_context(|| format!("no `{METADATA_NAME}` metadata record"))?;
    let field = |k: &str| {
        meta.get(k)
            .cloned()
            .with_context(|| format!("metadata `{METADATA_NAME}` lacks `{k}`"))
    };
    let scenario = scenario_file::parse(&field("scenario_toml")?, "in the recording")?;
    let scenario = NamedScenario {
        name: field("scenario")?,
        ..scenario
    };
    let components: Vec<String> = serde_json::from_str(&field("components")?)
        .context("metadata `components` is not a list of names")?;
    let seeds: Vec<u64> = serde_json::from_str(&field("seeds")?)
        .context("metadata `seeds` is not a list of seeds")?;
    let about = About {
        actor: field("actor")?,
        reward: field("reward")?,
        reward_program: field("reward_program")?,
        components,
    };
    let (n, e) = (scenario.scenario.pursuers(), scenario.scenario.evaders());
    let mut episodes: Vec<EpisodeLog> = seeds
        .iter()
        .map(|&seed| EpisodeLog {
            seed,
            frames: Vec::new(),
        })
        .collect();
    let options = mcap::read::Options::ValidateChunkCrcs.into();
    let stream =
        mcap::MessageStream::new_with_options(bytes, options).context("not an MCAP file")?;
    for (k, message) in stream.enumerate() {
        let message = message.with_context(|| format!("message {k} is damaged"))?;
        let topic = message.channel.topic.as_str();
        if ![STATE_TOPIC, ACTIONS_TOPIC, REWARD_TOPIC].contains(&topic) {
            continue;
        }
        let v: Value = serde_json::from_slice(&message.data)
            .with_context(|| format!("message {k} on {topic} is not JSON"))?;
        (|| -> Result<()> {
            let episode = index(&v, "episode")?;
            let step = index(&v, "step")?;
            let ep = episodes
                .get_mut(episode)
                .with_context(|| format!("episode {episode} is not among the seeds"))?;
            if topic == STATE_TOPIC {
                ensure!(step == ep.frames.len(), "step {step} is out of order");
                let frame = Frame {
                    pursuers: points(&v, "pursuers", n)?,
                    evaders: points(&v, "evaders", e)?,
                    captured: flags(&v, "captured", e)?,
                    actions: Vec::new(),
                    rewards: Vec::new(),
                };
                ep.frames.push(frame);
                return Ok(());
            }
            let frame = ep
                .frames
                .get_mut(step)
                .filter(|_| step > 0)
                .with_context(|| format!("step {step} has no state before it"))?;
            if topic == ACTIONS_TOPIC {
                frame.actions = points(&v, "pursuers", n)?;
            } else {
                frame.rewards = rewards(&v, &about.components, n)?;
            }
            Ok(())
        })()
        .with_context(|| format!("message {k} on {topic}"))?;
    }
    for (k, ep) in episodes.iter().enumerate() {
        ensure!(!ep.frames.is_empty(), "episode {k} has no steps");
        let incomplete = ep.frames[1..].iter().position(|f| {
            f.actions.len() != n || (!about.components.is_empty() && f.rewards.is_empty())
        });
        if let Some(t) = incomplete {
            bail!("episode {k} step {} lacks its actions or reward", t + 1);
        }
    }
    Ok(Recording {
        scenario,
        about,
        episodes,
    })
}

fn index(v: &Value, key: &str) -> Result<usize> {
    v.get(key)
        .and_then(Value::as_u64)
        .map(|x| x as usize)
        .with_context(|| format!("`{key}` is missing or not a whole number"))
}

fn list<'a>(v: &'a Value, key: &str, len: usize) -> Result<&'a [Value]> {
    let items = v
        .get(key)
        .and_then(Value::as_array)
        .with_context(|| format!("`{key}` is missing or not a list"))?;
    ensure!(
        items.len() == len,
        "`{key}` has {} entries, the scenario {len}",
        items.len()
    );
    Ok(items)
}

fn points(v: &Value, key: &str, len: usize) -> Result<Vec<Vec2>> {
    list(v, key, len)?
        .iter()
        .map(|p| {
            let c = |a: &str| p.get(a).and_then(Value::as_f64).map(|x| x as f32);
            match (c("x"), c("y")) {
                (Some(x), Some(y)) => Ok(Vec2::new(x, y)),
                _ => bail!("`{key}` holds a point without numbers x and y"),
            }
        })
        .collect()
}

fn flags(v: &Value, key: &str, len: usize) -> Result<Vec<bool>> {
    list(v, key, len)?
        .iter()
        .map(|b| {
            b.as_bool()
                .with_context(|| format!("`{key}` holds a non-boolean"))
        })
        .collect()
}

fn rewards(v: &Value, names: &[String], n: usize) -> Result<Vec<f32>> {
    let per = list(v, "pursuers", n)?;
    let mut out = vec![0.0; names.len() * n];
    for (i, p) in per.iter().enumerate() {
        for (c, name) in names.iter().enumerate() {
            out[c * n + i] = p
                .get(name)
                .and_then(Value::as_f64)
                .with_context(|| format!("pursuer {i} lacks component `{name}`"))?
                as f32;
        }
    }
    Ok(out)
}

/// A coordinate as written: four decimals are far below what a picture
/// shows and keep the JSON short.
fn q(x: f32) -> f64 {
    (f64::from(x) * 1e4).round() / 1e4
}

/// A reward value as its shortest f32 spelling, not f64's long expansion.
fn short(x: f32) -> Value {
    x.to_string()
        .parse::<f64>()
        .ok()
        .and_then(serde_json::Number::from_f64)
        .map_or(Value::Null, Value::Number)
}

fn xy(p: Vec2) -> Value {
    json!({"x": q(p.x), "y": q(p.y)})
}

fn state_message(k: usize, ep: &EpisodeLog, t: usize) -> Value {
    let f = &ep.frames[t];
    json!({
        "episode": k,
        "seed": ep.seed,
        "step": t,
        "pursuers": f.pursuers.iter().map(|p| xy(*p)).collect::<Vec<_>>(),
        "evaders": f.evaders.iter().map(|p| xy(*p)).collect::<Vec<_>>(),
        "captured": f.captured,
        "done": t + 1 == ep.frames.len(),
    })
}

fn actions_message(k: usize, t: usize, f: &Frame) -> Value {
    json!({
        "episode": k,
        "step": t,
        "pursuers": f.actions.iter().map(|p| xy(*p)).collect::<Vec<_>>(),
    })
}

fn reward_message(k: usize, t: usize, f: &Frame, names: &[String]) -> Result<Value> {
    let n = f.actions.len();
    ensure!(
        f.rewards.len() == names.len() * n,
        "step {t} has {} reward values for {} components and {n} pursuers",
        f.rewards.len(),
        names.len()
    );
    let mut team = Map::new();
    let mut pursuers = Vec::with_capacity(n);
    let mut total = 0.0f32;
    for i in 0..n {
        let mut p = Map::new();
        let mut sum = 0.0f32;
        for (c, name) in names.iter().enumerate() {
            let v = f.rewards[c * n + i];
            sum += v;
            p.insert(name.clone(), short(v));
        }
        p.insert("total".into(), short(sum));
        total += sum;
        pursuers.push(Value::Object(p));
    }
    for (c, name) in names.iter().enumerate() {
        let s: f32 = f.rewards[c * n..(c + 1) * n].iter().sum();
        team.insert(name.clone(), short(s));
    }
    Ok(
        json!({"episode": k, "step": t, "total": short(total), "components": team, "pursuers": pursuers}),
    )
}

// The scene, in Foxglove's JSON form (every SceneEntity field present).

type Rgba = [f64; 4];
const WALL: Rgba = [0.85, 0.85, 0.85, 1.0];
const OBSTACLE: Rgba = [0.45, 0.45, 0.5, 0.9];
const PURSUER: Rgba = [0.12, 0.47, 0.71, 1.0];
const CAPTURE: Rgba = [0.12, 0.47, 0.71, 0.2];
const EVADER: Rgba = [0.84, 0.15, 0.16, 1.0];
const CAUGHT: Rgba = [0.6, 0.6, 0.6, 1.0];

fn color(c: Rgba) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}

fn pose(p: Vec2) -> Value {
    json!({
        "position": {"x": q(p.x), "y": q(p.y), "z": 0.0},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
    })
}

fn point(p: Vec2) -> Value {
    json!({"x": q(p.x), "y": q(p.y), "z": 0.0})
}

/// `type`: 0 line strip, 2 line loop (Foxglove's LinePrimitive types).
fn line(kind: u8, points: &[Vec2], thickness: f32, c: Rgba) -> Value {
    json!({
        "type": kind,
        "pose": pose(Vec2::ZERO),
        "thickness": thickness,
        "scale_invariant": false,
        "points": points.iter().map(|p| point(*p)).collect::<Vec<_>>(),
        "color": color(c),
        "colors": [],
        "indices": [],
    })
}

fn text(p: Vec2, s: &str) -> Value {
    json!({
        "pose": pose(p + Vec2::new(0.0, 0.06)),
        "billboard": true,
        "font_size": 14.0,
        "scale_invariant": true,
        "color": color(WALL),
        "text": s,
    })
}

fn time(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn entity(ns: u64, id: &str, parts: &[(&str, Vec<Value>)]) -> Value {
    let mut e = json!({
        "timestamp": time(ns),
        "frame_id": "arena",
        "id": id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": false,
        "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
        "lines": [], "triangles": [], "texts": [], "models": [],
    });
    for (k, v) in parts {
        e[*k] = Value::Array(v.clone());
    }
    e
}

fn scene_update(sc: &Scenario, ep: &EpisodeLog, t: usize, ns: u64) -> Value {
    let p = sc.params();
    let f = &ep.frames[t];
    let h = sc.half_extent();
    let size = (2.0 * p.agent_radius).max(0.04);
    let ball = |at: Vec2, c: Rgba| json!({"pose": pose(at), "size": {"x": size, "y": size, "z": size}, "color": color(c)});
    // The capture circle as a flat translucent disc: a few numbers, where
    // a line loop would take dozens of points in every message.
    let reach = 2.0 * p.capture_radius;
    let disc = |at: Vec2| {
        json!({
            "pose": pose(at), "size": {"x": reach, "y": reach, "z": 0.002},
            "bottom_scale": 1.0, "top_scale": 1.0, "color": color(CAPTURE),
        })
    };
    let corners = [
        Vec2::new(-h.x, -h.y),
        Vec2::new(h.x, -h.y),
        Vec2::new(h.x, h.y),
        Vec2::new(-h.x, h.y),
    ];
    let (mut cylinders, mut triangles, mut outlines) = (Vec::new(), Vec::new(), Vec::new());
    for o in sc.obstacles() {
        match o {
            Obstacle::Circle(c) => cylinders.push(json!({
                "pose": pose(c.center),
                "size": {"x": 2.0 * c.radius, "y": 2.0 * c.radius, "z": 0.01},
                "bottom_scale": 1.0, "top_scale": 1.0, "color": color(OBSTACLE),
            })),
            Obstacle::Polygon(poly) => {
                let v = poly.vertices();
                // A fan from the first vertex fills a convex polygon.
                let fan: Vec<Value> = (1..v.len() - 1)
                    .flat_map(|k| [v[0], v[k], v[k + 1]])
                    .map(point)
                    .collect();
                triangles.push(json!({
                    "pose": pose(Vec2::ZERO), "points": fan,
                    "color": color(OBSTACLE), "colors": [], "indices": [],
                }));
                outlines.push(line(2, v, 0.01, OBSTACLE));
            }
        }
    }
    outlines.push(line(2, &corners, 0.015, WALL));
    let mut entities = vec![entity(
        ns,
        "arena",
        &[
            ("lines", outlines),
            ("cylinders", cylinders),
            ("triangles", triangles),
        ],
    )];
    let first = t.saturating_sub(TRAIL - 1);
    let trail = |pick: &dyn Fn(&Frame) -> Vec2| -> Vec<Vec2> {
        ep.frames[first..=t].iter().map(pick).collect()
    };
    for (i, at) in f.pursuers.iter().enumerate() {
        let path = trail(&|fr: &Frame| fr.pursuers[i]);
        entities.push(entity(
            ns,
            &format!("pursuer/{i}"),
            &[
                ("spheres", vec![ball(*at, PURSUER)]),
                ("cylinders", vec![disc(*at)]),
                ("lines", vec![line(0, &path, 0.008, PURSUER)]),
                ("texts", vec![text(*at, &format!("P{i}"))]),
            ],
        ));
    }
    for (j, at) in f.evaders.iter().enumerate() {
        let c = if f.captured[j] { CAUGHT } else { EVADER };
        let path = trail(&|fr: &Frame| fr.evaders[j]);
        let label = if f.captured[j] {
            format!("E{j} captured")
        } else {
            format!("E{j}")
        };
        entities.push(entity(
            ns,
            &format!("evader/{j}"),
            &[
                ("spheres", vec![ball(*at, c)]),
                ("lines", vec![line(0, &path, 0.008, c)]),
                ("texts", vec![text(*at, &label)]),
            ],
        ));
    }
    // A new episode clears the last one's entities.
    let deletions = if t == 0 {
        vec![json!({"timestamp": time(ns), "type": 1, "id": ""})]
    } else {
        Vec::new()
    };
    json!({"deletions": deletions, "entities": entities})
}

// JSON schemas of the messages, written here to match what is sent; the
// tests check every message against them and the scene against Foxglove's
// published schema.

fn object(title: Option<&str>, fields: &[(&str, Value)]) -> Value {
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

fn array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

fn num() -> Value {
    json!({"type": "number"})
}

fn int() -> Value {
    json!({"type": "integer", "minimum": 0})
}

fn nums(keys: &[&str]) -> Value {
    object(None, &keys.iter().map(|k| (*k, num())).collect::<Vec<_>>())
}

fn scene_schema() -> Value {
    let time = object(None, &[("sec", int()), ("nsec", int())]);
    let vec3 = nums(&["x", "y", "z"]);
    let pose = object(
        None,
        &[
            ("position", vec3.clone()),
            ("orientation", nums(&["x", "y", "z", "w"])),
        ],
    );
    let color = nums(&["r", "g", "b", "a"]);
    let colors = array(color.clone());
    let indices = array(int());
    let shape = |extra: &[(&str, Value)]| {
        let mut f = vec![
            ("pose", pose.clone()),
            ("size", vec3.clone()),
            ("color", color.clone()),
        ];
        f.extend(extra.iter().cloned());
        array(object(None, &f))
    };
    let entity = object(
        Some("foxglove.SceneEntity"),
        &[
            ("timestamp", time.clone()),
            ("frame_id", json!({"type": "string"})),
            ("id", json!({"type": "string"})),
            ("lifetime", time.clone()),
            ("frame_locked", json!({"type": "boolean"})),
            (
                "metadata",
                array(object(
                    None,
                    &[
                        ("key", json!({"type": "string"})),
                        ("value", json!({"type": "string"})),
                    ],
                )),
            ),
            ("arrows", array(json!({"type": "object"}))),
            ("cubes", shape(&[])),
            ("spheres", shape(&[])),
            (
                "cylinders",
                shape(&[("bottom_scale", num()), ("top_scale", num())]),
            ),
            (
                "lines",
                array(object(
                    None,
                    &[
                        ("type", json!({"type": "integer", "enum": [0, 1, 2]})),
                        ("pose", pose.clone()),
                        ("thickness", num()),
                        ("scale_invariant", json!({"type": "boolean"})),
                        ("points", array(vec3.clone())),
                        ("color", color.clone()),
                        ("colors", colors.clone()),
                        ("indices", indices.clone()),
                    ],
                )),
            ),
            (
                "triangles",
                array(object(
                    None,
                    &[
                        ("pose", pose.clone()),
                        ("points", array(vec3.clone())),
                        ("color", color.clone()),
                        ("colors", colors),
                        ("indices", indices),
                    ],
                )),
            ),
            (
                "texts",
                array(object(
                    None,
                    &[
                        ("pose", pose),
                        ("billboard", json!({"type": "boolean"})),
                        ("font_size", num()),
                        ("scale_invariant", json!({"type": "boolean"})),
                        ("color", color),
                        ("text", json!({"type": "string"})),
                    ],
                )),
            ),
            ("models", array(json!({"type": "object"}))),
        ],
    );
    let deletion = object(
        None,
        &[
            ("timestamp", time),
            ("type", json!({"type": "integer", "enum": [0, 1]})),
            ("id", json!({"type": "string"})),
        ],
    );
    object(
        Some("foxglove.SceneUpdate"),
        &[("deletions", array(deletion)), ("entities", array(entity))],
    )
}

fn state_schema() -> Value {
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

fn actions_schema() -> Value {
    object(
        Some("corral.Actions"),
        &[
            ("episode", int()),
            ("step", int()),
            ("pursuers", array(nums(&["x", "y"]))),
        ],
    )
}

fn reward_schema(names: &[String]) -> Value {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reward::expert::ExpertReward;

    fn recording() -> Recording {
        let named = scenario_file::load("4v2-obstacles", None).unwrap();
        let mut reward = ExpertReward::default();
        let about = About {
            actor: "greedy pursuit".into(),
            reward: "expert".into(),
            reward_program: String::new(),
            components: Vec::new(),
        };
        Recording::play(&named, Policy::Greedy, Some(&mut reward), &[3, 4], about).unwrap()
    }

    #[test]
    fn a_recording_reads_back_as_written() {
        let rec = recording();
        assert_eq!(rec.about.components, ["distance", "capture", "time"]);
        let back = Recording::read(&rec.to_mcap().unwrap(), "test").unwrap();
        assert_eq!(back.about, rec.about);
        assert_eq!(back.scenario.scenario, rec.scenario.scenario);
        assert_eq!(back.episodes.len(), 2);
        for (a, b) in rec.episodes.iter().zip(&back.episodes) {
            assert_eq!(
                (a.seed, a.steps(), a.captures()),
                (b.seed, b.steps(), b.captures())
            );
            for (fa, fb) in a.frames.iter().zip(&b.frames) {
                assert_eq!(fa.captured, fb.captured);
                for (p, r) in fa.pursuers.iter().zip(&fb.pursuers) {
                    assert!((*p - *r).length() < 1e-4, "{p} vs {r}");
                }
                for (x, y) in fa.rewards.iter().zip(&fb.rewards) {
                    assert!((x - y).abs() < 1e-6);
                }
            }
        }
    }

    #[test]
    fn the_same_episodes_give_the_same_bytes() {
        assert_eq!(
            recording().to_mcap().unwrap(),
            recording().to_mcap().unwrap()
        );
    }
}
