//! `corral eval --record` and `corral inspect`: a recording is a valid MCAP
//! file that the mcap crate reads message by message, inspect summarises it,
//! and damaged input is refused with the file and the fault named.

mod common;

use common::bin::{corral, corral_ok, temp_dir};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn record(dir: &Path, scenario: &str) -> PathBuf {
    let path = dir.join(format!("{scenario}.mcap"));
    corral_ok(&[
        "eval",
        "--scenario",
        scenario,
        "--baseline",
        "greedy",
        "--trials",
        "5",
        "--record",
        path.to_str().unwrap(),
        "--record-episodes",
        "3",
    ]);
    path
}

#[test]
fn a_recording_is_mcap_with_json_messages_on_every_topic() {
    let dir = temp_dir("mcap");
    let path = record(&dir, "4v2-obstacles");
    let bytes = std::fs::read(&path).unwrap();
    let mut per_topic: BTreeMap<String, usize> = BTreeMap::new();
    let mut last_state = serde_json::Value::Null;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(
            (
                schema.encoding.as_str(),
                m.channel.message_encoding.as_str()
            ),
            ("jsonschema", "json")
        );
        let expected = match m.channel.topic.as_str() {
            "/scene" => "foxglove.SceneUpdate",
            "/state" => "corral.State",
            "/actions" => "corral.Actions",
            "/reward" => "corral.Reward",
            t => panic!("unexpected topic {t}"),
        };
        assert_eq!(schema.name, expected);
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        if m.channel.topic == "/scene" {
            let ids: Vec<&str> = v["entities"]
                .as_array()
                .unwrap()
                .iter()
                .map(|e| e["id"].as_str().unwrap())
                .collect();
            assert_eq!(
                ids,
                [
                    "arena",
                    "pursuer/0",
                    "pursuer/1",
                    "pursuer/2",
                    "pursuer/3",
                    "evader/0",
                    "evader/1"
                ]
            );
            // 4v2-obstacles has discs and polygons: drawn in the arena entity.
            let arena = &v["entities"][0];
            let shapes = arena["cylinders"].as_array().unwrap().len()
                + arena["triangles"].as_array().unwrap().len();
            assert!(shapes > 0, "{arena}");
        }
        if m.channel.topic == "/state" {
            last_state = v;
        }
        *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
    }
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.channels.len(), 4);
    let scenes = per_topic["/scene"];
    assert_eq!(per_topic["/state"], scenes);
    // Every step but the starts has actions and rewards.
    assert_eq!(per_topic["/actions"], scenes - 3);
    assert_eq!(per_topic["/reward"], scenes - 3);
    assert_eq!(last_state["episode"], 2);
    assert_eq!(last_state["done"], true);

    let out = corral(&["inspect", path.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("4 pursuers, 2 evaders, 4 obstacles), 3 episodes")
            && stdout.contains("actor: greedy pursuit")
            && stdout.contains("reward: expert (distance, capture, time)")
            && stdout.contains("episode 2: seed 1099511627778"),
        "{stdout}"
    );
    // The steps inspect counts are the ones recorded.
    let steps: usize = stdout
        .lines()
        .filter_map(|l| {
            l.split(", ")
                .nth(1)?
                .strip_suffix(" steps")?
                .parse::<usize>()
                .ok()
        })
        .sum();
    assert_eq!(steps, scenes - 3, "{stdout}");
    // The command's name before `inspect` still works.
    let old = corral(&["replay", path.to_str().unwrap()]);
    assert_eq!(old.stdout, out.stdout);
}

fn inspect_error(path: &Path) -> String {
    let out = corral(&["inspect", path.to_str().unwrap()]);
    assert!(!out.status.success());
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn damaged_recordings_are_refused_naming_the_file_and_the_fault() {
    let dir = temp_dir("damaged");
    let good = std::fs::read(record(&dir, "3v1")).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "truncated",
            good[..good.len() / 2].to_vec(),
            "the file is truncated",
        ),
        ("empty", Vec::new(), "not an MCAP file"),
        (
            "text",
            b"step,x,y\n1,0.5,0.5\n".to_vec(),
            "not an MCAP file",
        ),
        (
            "crc",
            {
                // A flipped byte inside the first chunk's compressed data.
                let mut b = good.clone();
                let at = b.windows(4).position(|w| w == b"zstd").unwrap() + 40;
                b[at] ^= 0x55;
                b
            },
            "record 1 is damaged",
        ),
        (
            // The recording fuzz target's find: a message inside a chunk
            // declaring a length no memory holds panicked in mcap's reader.
            "forged-length",
            std::fs::read(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../fuzz/regressions/recording/chunk-record-length"
            ))
            .unwrap(),
            "record 3 is damaged: a chunk's zstd data does not decompress",
        ),
        (
            // The next find: an uncompressed chunk whose record is longer
            // than the chunk overflowed mcap's sans-io reader.
            "uncompressed-chunk-length",
            std::fs::read(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../fuzz/regressions/recording/uncompressed-chunk-length"
            ))
            .unwrap(),
            "record 1 is damaged: a chunk holds 64 bytes, not the 8631 it declares",
        ),
        (
            // And one more: an attachment too short for its CRC panicked in
            // mcap's parser of it; Corral reads no attachments.
            "short-attachment",
            std::fs::read(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../fuzz/regressions/recording/short-attachment"
            ))
            .unwrap(),
            "record 1 is damaged: MCAP file ended in the middle of a record",
        ),
    ];
    for (name, bytes, fault) in cases {
        let path = dir.join(format!("{name}.mcap"));
        std::fs::write(&path, bytes).unwrap();
        let err = inspect_error(&path);
        assert!(
            err.contains(&path.display().to_string()) && err.contains(fault),
            "{name}: {err}"
        );
    }
    // A valid MCAP file that Corral did not write.
    let foreign = dir.join("foreign.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&foreign).unwrap(),
    ))
    .unwrap();
    w.finish().unwrap();
    drop(w);
    let err = inspect_error(&foreign);
    assert!(
        err.contains("foreign.mcap") && err.contains("no `corral.recording` metadata record"),
        "{err}"
    );
}
