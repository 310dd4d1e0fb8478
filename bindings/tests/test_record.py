"""Recordings written by `corral eval --record`: read back by the independent
`mcap` package, every message valid against Foxglove's published JSON schema
of its type (and the file's own), and loaded by `corral.load_recording` into
arrays that match the game played again from Python."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

import corral

REPO = Path(__file__).resolve().parents[2]
FOXGLOVE = REPO / "target" / "foxglove-schemas" / "jsonschema"


def record(corral_bin: Path, out: Path, scenario: str, episodes: int = 3) -> Path:
    subprocess.run(
        [corral_bin, "eval", "--scenario", scenario, "--baseline", "greedy", "--trials", "3",
         "--record", out, "--record-episodes", str(episodes)],
        check=True, capture_output=True,
    )
    return out


@pytest.fixture(scope="module")
def obstacles_recording(corral_bin: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return record(corral_bin, tmp_path_factory.mktemp("rec") / "obstacles.mcap", "4v2-obstacles")


def foxglove_schema(name: str) -> dict:
    path = FOXGLOVE / f"{name}.json"
    assert path.exists(), f"{path} is missing: scripts/foxglove-schemas installs Foxglove's schemas"
    return json.loads(path.read_text())


def test_every_message_validates_against_foxglove_and_its_own_schema(obstacles_recording: Path) -> None:
    official = jsonschema.Draft7Validator(foxglove_schema("foxglove.SceneUpdate"))
    own: dict[int, jsonschema.Draft7Validator] = {}
    topics: dict[str, int] = {}
    with open(obstacles_recording, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for schema, channel, message in reader.iter_messages():
            assert (schema.encoding, channel.message_encoding) == ("jsonschema", "json")
            data = json.loads(message.data)
            if schema.id not in own:
                own[schema.id] = jsonschema.Draft7Validator(json.loads(schema.data))
            own[schema.id].validate(data)
            if schema.name == "foxglove.SceneUpdate":
                official.validate(data)
                kinds = {k for e in data["entities"] for k in ("spheres", "cylinders", "lines", "triangles", "texts") if e[k]}
                assert kinds == {"spheres", "cylinders", "lines", "triangles", "texts"}
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
    assert set(topics) == {"/scene", "/state", "/actions", "/reward"}
    assert topics["/state"] == topics["/scene"] == topics["/actions"] + 3
    m = meta["corral.recording"]
    assert m["scenario"] == "4v2-obstacles" and m["actor"] == "greedy pursuit"
    assert json.loads(m["components"]) == ["distance", "capture", "time"]
    assert "[[obstacles]]" in m["scenario_toml"]


def test_a_wrong_scene_fails_the_official_schema(obstacles_recording: Path) -> None:
    # The check can fail: an entity without its lifetime is refused.
    official = jsonschema.Draft7Validator(foxglove_schema("foxglove.SceneUpdate"))
    with open(obstacles_recording, "rb") as f:
        _, _, message = next(make_reader(f).iter_messages(topics=["/scene"]))
    data = json.loads(message.data)
    del data["entities"][0]["lifetime"]
    assert not official.is_valid(data)


def test_load_recording_matches_the_game_played_again(corral_bin: Path, tmp_path: Path) -> None:
    rec = corral.load_recording(record(corral_bin, tmp_path / "3v1.mcap", "3v1"))
    scenario = corral.Scenario("3v1", "greedy")
    assert rec["components"] == ["distance", "capture", "time"]
    assert [e["seed"] for e in rec["episodes"]] == [corral.EVAL_SEED + k for k in range(3)]
    for ep in rec["episodes"]:
        ref = corral.rollout(None, scenario, ep["seed"])
        assert (ep["steps"], ep["success"]) == (ref["steps"], ref["success"])
        t = ep["steps"]
        assert ep["pursuers"].shape == (t + 1, 3, 2) and ep["actions"].shape == (t, 3, 2)
        # Positions are written to four decimals.
        np.testing.assert_allclose(ep["pursuers"], ref["pursuers"], atol=6e-5)
        np.testing.assert_allclose(ep["evaders"], ref["evaders"], atol=6e-5)
        np.testing.assert_allclose(ep["actions"], ref["actions"], atol=6e-5)
        np.testing.assert_array_equal(ep["captured"], ref["captured"])
        # The rewards are the expert reward's, step for step.
        game = corral.Game(scenario, ep["seed"])
        for k in range(t):
            out = game.step(ref["actions"][k])
            for c in rec["components"]:
                np.testing.assert_allclose(ep["rewards"][c][k], out["components"][c], rtol=1e-6, atol=1e-6)


def test_damaged_recordings_raise_naming_the_file(corral_bin: Path, tmp_path: Path) -> None:
    good = record(corral_bin, tmp_path / "good.mcap", "3v1", episodes=1).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good[: len(good) // 2])
    with pytest.raises(corral.RecordingError, match="cut.mcap"):
        corral.load_recording(cut)
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording")
    with pytest.raises(corral.RecordingError, match="notes.mcap"):
        corral.load_recording(text)
