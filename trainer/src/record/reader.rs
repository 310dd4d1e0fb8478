//! Reading a recording back: every record's length checked before it is
//! trusted, chunks unpacked with their CRCs checked, and each topic's
//! messages put back into episodes.

use super::episode::{
    ACTIONS_TOPIC, About, EpisodeLog, Frame, METADATA_NAME, REWARD_TOPIC, Recording, STATE_TOPIC,
};
use super::messages::{ActionsMessage, RewardMessage, StateMessage, Xy, q};
use crate::scenario_file::{self, NamedScenario};
use anyhow::{Context, Result, bail, ensure};
use corral_core::Vec2;
use serde::Deserialize;
use std::collections::{BTreeMap, HashMap};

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
pub(super) fn records(mut bytes: &[u8]) -> Result<Vec<mcap::records::Record<'static>>> {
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
pub(super) fn chunk_records(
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

pub(super) fn read(bytes: &[u8]) -> Result<Recording> {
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

/// A message of a topic; serde's error says what does not fit and where.
pub(super) fn parse<'a, T: Deserialize<'a>>(data: &'a [u8]) -> Result<T> {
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
pub(super) fn points(items: &[Xy], key: &str, len: usize) -> Result<Vec<Vec2>> {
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

pub(super) fn rewards(
    per: &[BTreeMap<String, Option<f64>>],
    names: &[String],
    n: usize,
) -> Result<Vec<f32>> {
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
