//! Recording: episodes played by a policy, with every step's positions,
//! actions and reward components, written as MCAP files that Foxglove opens
//! as they are, and read back (`corral inspect`, the run report, Python).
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

pub mod foxglove;

use crate::reward::{Reward, RewardInput};
use crate::scenario_file::{self, NamedScenario};
use crate::sim::eval;
use crate::sim::rollout::Policy;
use crate::sim::rollout::{self, Observer, Step};
use anyhow::{Context, Result, anyhow, bail, ensure};
use corral_core::{Game, Obstacle, Scenario, Vec2};
use foxglove::{
    Color, CylinderPrimitive, LinePrimitive, Pose, Quaternion, SceneEntity, SceneEntityDeletion,
    SceneUpdate, SpherePrimitive, TextPrimitive, Time, TrianglePrimitive, Vector3,
};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};
use std::collections::{BTreeMap, HashMap};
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

    /// Writes the MCAP file to `path`, atomically (a temporary file, then a
    /// rename): a full disk or a kill leaves the old file or none, never
    /// part of one.
    pub fn write_file(&self, path: &Path) -> Result<()> {
        let bytes = self.to_mcap()?;
        let tmp = path.with_extension("mcap.tmp");
        std::fs::write(&tmp, &bytes)
            .and_then(|()| std::fs::rename(&tmp, path))
            .inspect_err(|_| {
                let _ = std::fs::remove_file(&tmp);
            })
            .with_context(|| format!("writing {} ({} bytes)", path.display(), bytes.len()))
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
                let mut put = |channel_id: u16, data: Vec<u8>| -> Result<()> {
                    sequence += 1;
                    let header = mcap::records::MessageHeader {
                        channel_id,
                        sequence,
                        log_time: time,
                        publish_time: time,
                    };
                    Ok(m.write_to_known_channel(&header, &data)?)
                };
                put(scene, serde_json::to_vec(&scene_update(sc, ep, t, time))?)?;
                put(state, serde_json::to_vec(&state_message(k, ep, t))?)?;
                if t > 0 {
                    put(actions, serde_json::to_vec(&actions_message(k, t, f))?)?;
                    if let Some(id) = reward {
                        let message = reward_message(k, t, f, &self.about.components)?;
                        put(id, serde_json::to_vec(&message)?)?;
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

/// Most bytes one record may hold, in a chunk or not: a hundred times what
/// a recording of many episodes puts in its largest.
const MAX_RECORD_BYTES: usize = 64 << 20;

/// Every record of `bytes` that Corral reads, chunks unpacked (their CRCs
/// checked), in order.
/// mcap's own readers trust the lengths inside a chunk: `MessageStream`
/// reserves whatever a record declares (capacity overflow) and the sans-io
/// reader subtracts it from what the chunk has left (overflow), both found
/// by the `recording` fuzz target. So mcap's sans-io reader walks the file
/// with a record limit and yields chunks whole, and [`chunk_records`]
/// unpacks them with every length checked.
fn records(mut bytes: &[u8]) -> Result<Vec<mcap::records::Record<'static>>> {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(MAX_RECORD_BYTES)
            .with_emit_chunks(true),
    );
    let mut out = Vec::new();
    // Faults name the file's record by its place (from 0, a chunk as one).
    let mut n = 0;
    while let Some(event) = reader.next_event() {
        match event.with_context(|| format!("record {n} is damaged"))? {
            LinearReadEvent::ReadRequest(need) => {
                let len = need.min(bytes.len());
                reader.insert(len).copy_from_slice(&bytes[..len]);
                reader.notify_read(len);
                bytes = &bytes[len..];
            }
            LinearReadEvent::Record { data, opcode } => {
                match parse_record(opcode, data)
                    .with_context(|| format!("record {n} is damaged"))?
                {
                    Some(mcap::records::Record::Chunk { header, data }) => {
                        chunk_records(&header, &data, &mut out)
                            .with_context(|| format!("record {n} is damaged"))?
                    }
                    Some(record) => out.push(record.into_owned()),
                    None => {}
                }
                n += 1;
            }
        }
    }
    Ok(out)
}

/// The record of `opcode`, parsed by mcap, if it is one Corral reads; the
/// rest are skipped unparsed, so that mcap's parsers of records Corral never
/// uses cannot fail on a forged one (its attachment parser panicked on one
/// too short for its CRC, found by the `recording` fuzz target).
fn parse_record(opcode: u8, data: &[u8]) -> Result<Option<mcap::records::Record<'_>>> {
    use mcap::records::op;
    Ok(match opcode {
        op::CHANNEL | op::MESSAGE | op::CHUNK | op::METADATA => {
            Some(mcap::parse_record(opcode, data)?)
        }
        _ => None,
    })
}

/// Appends the records inside one chunk to `out`.
fn chunk_records(
    header: &mcap::records::ChunkHeader,
    data: &[u8],
    out: &mut Vec<mcap::records::Record<'static>>,
) -> Result<()> {
    let size = usize::try_from(header.uncompressed_size)
        .ok()
        .filter(|&n| n <= MAX_RECORD_BYTES)
        .with_context(|| {
            format!(
                "a chunk declares {} bytes, over the limit of {MAX_RECORD_BYTES}",
                header.uncompressed_size
            )
        })?;
    let plain = match header.compression.as_str() {
        "" => std::borrow::Cow::Borrowed(data),
        "zstd" => std::borrow::Cow::Owned(
            zstd::bulk::decompress(data, size)
                .context("a chunk's zstd data does not decompress")?,
        ),
        other => bail!("a chunk is compressed with `{other}`, which Corral does not read"),
    };
    ensure!(
        plain.len() == size,
        "a chunk holds {} bytes, not the {size} it declares",
        plain.len()
    );
    // Zero means the writer left the CRC out.
    let crc = crc32fast::hash(&plain);
    ensure!(
        header.uncompressed_crc == 0 || crc == header.uncompressed_crc,
        "a chunk's CRC is {crc:08x}, not the {:08x} it declares",
        header.uncompressed_crc
    );
    let mut rest = &plain[..];
    while let Some((&opcode, after)) = rest.split_first() {
        let Some((len, body)) = after.split_first_chunk::<8>() else {
            bail!("a record inside a chunk is cut short");
        };
        let len = u64::from_le_bytes(*len);
        let Some((data, next)) = usize::try_from(len)
            .ok()
            .and_then(|n| body.split_at_checked(n))
        else {
            bail!("a record inside a chunk declares {len} bytes, past the chunk's end");
        };
        if let Some(record) = parse_record(opcode, data)? {
            out.push(record.into_owned());
        }
        rest = next;
    }
    Ok(())
}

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
    let records = records(bytes)?;
    let mut meta = None;
    for record in &records {
        if let mcap::records::Record::Metadata(m) = record
            && m.name == METADATA_NAME
        {
            meta = Some(m.metadata.clone());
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
    let mut topics = HashMap::new();
    let mut k = 0;
    for record in &records {
        let (channel, data) = match record {
            mcap::records::Record::Channel(c) => {
                topics.insert(c.id, c.topic.as_str());
                continue;
            }
            mcap::records::Record::Message { header, data } => (header.channel_id, data),
            _ => continue,
        };
        k += 1;
        let Some(&topic) = topics.get(&channel) else {
            bail!(
                "message {} is on channel {channel}, which no record defines",
                k - 1
            );
        };
        if ![STATE_TOPIC, ACTIONS_TOPIC, REWARD_TOPIC].contains(&topic) {
            continue;
        }
        let k = k - 1;
        (|| -> Result<()> {
            if topic == STATE_TOPIC {
                let m: StateMessage = parse(data)?;
                let frame = Frame {
                    pursuers: points(&m.pursuers, "pursuers", n)?,
                    evaders: points(&m.evaders, "evaders", e)?,
                    captured: sized(m.captured, "captured", e)?,
                    actions: Vec::new(),
                    rewards: Vec::new(),
                };
                let ep = episode_of(&mut episodes, m.episode)?;
                ensure!(m.step == ep.frames.len(), "step {} is out of order", m.step);
                ep.frames.push(frame);
            } else if topic == ACTIONS_TOPIC {
                let m: ActionsMessage = parse(data)?;
                let actions = points(&m.pursuers, "pursuers", n)?;
                frame_of(&mut episodes, m.episode, m.step)?.actions = actions;
            } else {
                let m: RewardMessage = parse(data)?;
                let rewards = rewards(&m.pursuers, &about.components, n)?;
                frame_of(&mut episodes, m.episode, m.step)?.rewards = rewards;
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

/// A pursuer's or evader's position, or a command.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Xy {
    x: f64,
    y: f64,
}

impl Xy {
    /// A coordinate as written: four decimals are far below what a picture
    /// shows and keep the JSON short.
    fn of(p: Vec2) -> Self {
        Self {
            x: q(p.x),
            y: q(p.y),
        }
    }
}

/// `/state`: positions and capture flags after a step.
#[derive(Serialize, Deserialize)]
struct StateMessage {
    episode: usize,
    seed: u64,
    step: usize,
    pursuers: Vec<Xy>,
    evaders: Vec<Xy>,
    captured: Vec<bool>,
    done: bool,
}

/// `/actions`: the commands that led to a step.
#[derive(Serialize, Deserialize)]
struct ActionsMessage {
    episode: usize,
    step: usize,
    pursuers: Vec<Xy>,
}

/// `/reward`: every component per pursuer (with each pursuer's total),
/// summed over the team, and the team's total. A value that is not finite
/// is written as null; reading needs only each pursuer's components, so a
/// total that overflowed does not make a recording unreadable.
#[derive(Serialize, Deserialize)]
struct RewardMessage {
    episode: usize,
    step: usize,
    total: Option<f64>,
    components: BTreeMap<String, Option<f64>>,
    pursuers: Vec<BTreeMap<String, Option<f64>>>,
}

/// A message of a topic; serde's error says what does not fit and where.
fn parse<'a, T: Deserialize<'a>>(data: &'a [u8]) -> Result<T> {
    serde_json::from_slice(data).context("not a message of its topic")
}

fn episode_of(episodes: &mut [EpisodeLog], episode: usize) -> Result<&mut EpisodeLog> {
    episodes
        .get_mut(episode)
        .with_context(|| format!("episode {episode} is not among the seeds"))
}

fn frame_of(episodes: &mut [EpisodeLog], episode: usize, step: usize) -> Result<&mut Frame> {
    episode_of(episodes, episode)?
        .frames
        .get_mut(step)
        .filter(|_| step > 0)
        .with_context(|| format!("step {step} has no state before it"))
}

/// `items`, when the scenario has `len` of them.
fn sized<T>(items: Vec<T>, key: &str, len: usize) -> Result<Vec<T>> {
    ensure!(
        items.len() == len,
        "`{key}` has {} entries, the scenario {len}",
        items.len()
    );
    Ok(items)
}

/// Points as the writer would write them: finite, to four decimals (so a
/// recording that reads writes out and reads back the same; the recording
/// fuzz target found one with more digits that did not).
fn points(items: &[Xy], key: &str, len: usize) -> Result<Vec<Vec2>> {
    let coordinate = |v: f64, i: usize| {
        let x = q(v as f32);
        ensure!(
            x.is_finite(),
            "`{key}` entry {i} has a coordinate ({v:e}) beyond an f32's range"
        );
        Ok(x as f32)
    };
    let all = items
        .iter()
        .enumerate()
        .map(|(i, p)| Ok(Vec2::new(coordinate(p.x, i)?, coordinate(p.y, i)?)))
        .collect::<Result<_>>()?;
    sized(all, key, len)
}

fn rewards(per: &[BTreeMap<String, Option<f64>>], names: &[String], n: usize) -> Result<Vec<f32>> {
    sized(per.to_vec(), "pursuers", n)?;
    let mut out = vec![0.0; names.len() * n];
    for (i, p) in per.iter().enumerate() {
        for (c, name) in names.iter().enumerate() {
            out[c * n + i] = p
                .get(name)
                .copied()
                .flatten()
                .with_context(|| format!("pursuer {i} lacks a number for component `{name}`"))?
                as f32;
        }
    }
    Ok(out)
}

fn q(x: f32) -> f64 {
    (f64::from(x) * 1e4).round() / 1e4
}

/// A reward value as its shortest f32 spelling, not f64's long expansion
/// (serde_json writes a value that is not finite as null).
fn short(x: f32) -> f64 {
    x.to_string().parse::<f64>().unwrap_or(f64::NAN)
}

fn state_message(k: usize, ep: &EpisodeLog, t: usize) -> StateMessage {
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

fn actions_message(k: usize, t: usize, f: &Frame) -> ActionsMessage {
    ActionsMessage {
        episode: k,
        step: t,
        pursuers: f.actions.iter().map(|p| Xy::of(*p)).collect(),
    }
}

fn reward_message(k: usize, t: usize, f: &Frame, names: &[String]) -> Result<RewardMessage> {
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

// The scene: the arena, then each agent with its trail and label.

const WALL: Color = rgba(0.85, 0.85, 0.85, 1.0);
const OBSTACLE: Color = rgba(0.45, 0.45, 0.5, 0.9);
const PURSUER: Color = rgba(0.12, 0.47, 0.71, 1.0);
const CAPTURE: Color = rgba(0.12, 0.47, 0.71, 0.2);
const EVADER: Color = rgba(0.84, 0.15, 0.16, 1.0);
const CAUGHT: Color = rgba(0.6, 0.6, 0.6, 1.0);

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

fn point(p: Vec2) -> Vector3 {
    Vector3 {
        x: q(p.x),
        y: q(p.y),
        z: 0.0,
    }
}

fn pose(p: Vec2) -> Pose {
    Pose {
        position: point(p),
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    }
}

/// `kind`: 0 line strip, 2 line loop.
fn line(kind: u8, points: &[Vec2], thickness: f64, color: Color) -> LinePrimitive {
    LinePrimitive {
        kind,
        pose: pose(Vec2::ZERO),
        thickness,
        scale_invariant: false,
        points: points.iter().map(|p| point(*p)).collect(),
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

fn text(p: Vec2, text: String) -> TextPrimitive {
    TextPrimitive {
        pose: pose(p + Vec2::new(0.0, 0.06)),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: WALL,
        text,
    }
}

/// A flat cylinder of diameter `d` and height `h` at `at`.
fn disc(at: Vec2, d: f64, h: f64, color: Color) -> CylinderPrimitive {
    CylinderPrimitive {
        pose: pose(at),
        size: Vector3 { x: d, y: d, z: h },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color,
    }
}

fn scene_update(sc: &Scenario, ep: &EpisodeLog, t: usize, ns: u64) -> SceneUpdate {
    let p = sc.params();
    let f = &ep.frames[t];
    let h = sc.half_extent();
    let time = Time::from_nanos(ns);
    let size = f64::from((2.0 * p.agent_radius).max(0.04));
    let ball = |at: Vec2, color: Color| SpherePrimitive {
        pose: pose(at),
        size: Vector3 {
            x: size,
            y: size,
            z: size,
        },
        color,
    };
    // The capture circle as a flat translucent disc: a few numbers, where
    // a line loop would take dozens of points in every message.
    let reach = f64::from(2.0 * p.capture_radius);
    let corners = [
        Vec2::new(-h.x, -h.y),
        Vec2::new(h.x, -h.y),
        Vec2::new(h.x, h.y),
        Vec2::new(-h.x, h.y),
    ];
    let mut arena = SceneEntity::new(time, "arena".into());
    for o in sc.obstacles() {
        match o {
            Obstacle::Circle(c) => {
                arena
                    .cylinders
                    .push(disc(c.center, f64::from(2.0 * c.radius), 0.01, OBSTACLE))
            }
            Obstacle::Polygon(poly) => {
                let v = poly.vertices();
                // A fan from the first vertex fills a convex polygon.
                let fan = (1..v.len() - 1)
                    .flat_map(|k| [v[0], v[k], v[k + 1]])
                    .map(point)
                    .collect();
                arena.triangles.push(TrianglePrimitive {
                    pose: pose(Vec2::ZERO),
                    points: fan,
                    color: OBSTACLE,
                    colors: Vec::new(),
                    indices: Vec::new(),
                });
                arena.lines.push(line(2, v, 0.01, OBSTACLE));
            }
        }
    }
    arena.lines.push(line(2, &corners, 0.015, WALL));
    let mut entities = vec![arena];
    let first = t.saturating_sub(TRAIL - 1);
    let trail = |pick: &dyn Fn(&Frame) -> Vec2| -> Vec<Vec2> {
        ep.frames[first..=t].iter().map(pick).collect()
    };
    for (i, at) in f.pursuers.iter().enumerate() {
        let mut e = SceneEntity::new(time, format!("pursuer/{i}"));
        e.spheres.push(ball(*at, PURSUER));
        e.cylinders.push(disc(*at, reach, 0.002, CAPTURE));
        e.lines.push(line(
            0,
            &trail(&|fr: &Frame| fr.pursuers[i]),
            0.008,
            PURSUER,
        ));
        e.texts.push(text(*at, format!("P{i}")));
        entities.push(e);
    }
    for (j, at) in f.evaders.iter().enumerate() {
        let (color, label) = if f.captured[j] {
            (CAUGHT, format!("E{j} captured"))
        } else {
            (EVADER, format!("E{j}"))
        };
        let mut e = SceneEntity::new(time, format!("evader/{j}"));
        e.spheres.push(ball(*at, color));
        e.lines
            .push(line(0, &trail(&|fr: &Frame| fr.evaders[j]), 0.008, color));
        e.texts.push(text(*at, label));
        entities.push(e);
    }
    // A new episode clears the last one's entities.
    let deletions = if t == 0 {
        vec![SceneEntityDeletion {
            timestamp: time,
            kind: 1,
            id: String::new(),
        }]
    } else {
        Vec::new()
    };
    SceneUpdate {
        deletions,
        entities,
    }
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

    #[test]
    fn a_record_longer_than_its_chunk_is_an_error() {
        // An uncompressed chunk of 12 bytes whose one record declares 1000.
        let mut data = vec![mcap::records::op::METADATA];
        data.extend(1000u64.to_le_bytes());
        data.extend([0, 0, 0]);
        let header = mcap::records::ChunkHeader {
            message_start_time: 0,
            message_end_time: 0,
            uncompressed_size: data.len() as u64,
            uncompressed_crc: 0,
            compression: String::new(),
            compressed_size: data.len() as u64,
        };
        let err = chunk_records(&header, &data, &mut Vec::new()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "a record inside a chunk declares 1000 bytes, past the chunk's end"
        );
    }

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

    /// Components near f32's limit sum to infinity, written as null: the
    /// recording still reads, with every component as recorded.
    #[test]
    fn an_overflowing_total_does_not_spoil_a_recording() {
        let mut rec = recording();
        for f in &mut rec.episodes[0].frames[1..] {
            f.rewards.fill(f32::MAX);
        }
        let bytes = rec.to_mcap().unwrap();
        let back = Recording::read(&bytes, "test").unwrap();
        assert!(
            back.episodes[0].frames[1]
                .rewards
                .iter()
                .all(|r| *r == f32::MAX)
        );
    }

    /// The recording fuzz target's find: a recording whose positions have
    /// more digits than Corral writes read, but did not read back the same
    /// once written.
    #[test]
    fn a_recording_that_reads_writes_out_and_reads_back_the_same() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../fuzz/regressions/recording/extra-digits"
        );
        let rec = Recording::read(&std::fs::read(path).unwrap(), path).unwrap();
        let back = Recording::read(&rec.to_mcap().unwrap(), "rewritten").unwrap();
        assert_eq!(format!("{rec:?}"), format!("{back:?}"));
    }

    #[test]
    fn points_are_read_as_written_and_must_fit_an_f32() {
        let read = points(
            &[Xy {
                x: 0.079736,
                y: 3966.0001,
            }],
            "pursuers",
            1,
        )
        .unwrap();
        assert_eq!(read[0].x, 0.0797);
        let again = points(&[Xy::of(read[0])], "pursuers", 1).unwrap();
        assert_eq!(again, read);
        let err = points(&[Xy { x: 0.0, y: 1e300 }], "evaders", 1).unwrap_err();
        assert_eq!(
            err.to_string(),
            "`evaders` entry 0 has a coordinate (1e300) beyond an f32's range"
        );
    }

    #[test]
    fn the_same_episodes_give_the_same_bytes() {
        assert_eq!(
            recording().to_mcap().unwrap(),
            recording().to_mcap().unwrap()
        );
    }
}
