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

mod episode;
pub mod foxglove;
mod messages;
mod reader;
mod scene;

use episode::EPISODE_GAP;
pub use episode::{
    ACTIONS_TOPIC, About, EpisodeLog, Frame, METADATA_NAME, REWARD_TOPIC, Recording, SCENE_TOPIC,
    STATE_TOPIC,
};
use messages::{
    actions_message, actions_schema, reward_message, reward_schema, state_message, state_schema,
};
use scene::{scene_schema, scene_update};

use crate::reward::{Reward, RewardInput};
use crate::scenario_file::NamedScenario;
use crate::sim::eval;
use crate::sim::rollout::Policy;
use crate::sim::rollout::{self, Observer, Step};
use anyhow::{Context, Result, anyhow};
use corral_core::{Game, Scenario};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::{Cursor, Seek, Write};
use std::path::Path;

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
            metadata: self.metadata()?,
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

    fn metadata(&self) -> Result<BTreeMap<String, String>> {
        let a = &self.about;
        let seeds: Vec<u64> = self.episodes.iter().map(|e| e.seed).collect();
        let fields: [(&str, String); 8] = [
            ("scenario", self.scenario.name.clone()),
            ("scenario_toml", self.scenario.to_toml()?),
            ("seeds", json!(seeds).to_string()),
            ("actor", a.actor.clone()),
            ("reward", a.reward.clone()),
            ("reward_program", a.reward_program.clone()),
            ("components", json!(a.components).to_string()),
            ("corral_version", env!("CARGO_PKG_VERSION").to_string()),
        ];
        Ok(fields
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect())
    }

    /// Reads a recording written by [`Recording::write`] back; `origin`
    /// names the input in errors.
    pub fn read(bytes: &[u8], origin: &str) -> Result<Self> {
        reader::read(bytes).with_context(|| format!("{origin} is not a readable Corral recording"))
    }

    /// Reads the recording in `path`.
    pub fn read_file(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        Self::read(&bytes, &path.display().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::messages::Xy;
    use super::reader::{chunk_records, points};
    use super::*;
    use crate::reward::expert::ExpertReward;
    use crate::scenario_file;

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
