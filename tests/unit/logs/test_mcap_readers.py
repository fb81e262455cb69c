"""The MCAP flight log as readers nobody here wrote see it: the ``mcap`` package's reader
lists every channel with its schema, every message decodes as JSON and validates against its
channel's JSON schema (``jsonschema``), and the channels Foxglove draws carry Foxglove's
well-known schema names."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from tests.unit.logs.helpers import SECONDS, fly_into

FOXGLOVE = {
    "/homing/scene": "foxglove.SceneUpdate",
    "/homing/scene/home": "foxglove.SceneUpdate",
    "/homing/events": "foxglove.Log",
    "/tf": "foxglove.FrameTransform",
}
"""Written out here, not taken from the code: the names Foxglove's panels look for."""

PROJECT = {
    "/homing/state", "/homing/transitions", "/homing/bearings/measured",
    "/homing/bearings/tracked", "/homing/bearings/home", "/homing/field", "/homing/accel",
    "/homing/safety", "/homing/velocity", "/homing/gimbal", "/homing/arrival",
}


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """One short flight logged as MCAP and JSONL at once (shared by this module's tests)."""
    d = tmp_path_factory.mktemp("flight")
    fly_into([d / "f.mcap", d / "f.jsonl"])
    return d / "f.mcap", d / "f.jsonl"


def _messages(path: Path) -> tuple[dict[str, str], dict[str, list[tuple[int, dict]]]]:
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {ch.topic: summary.schemas[ch.schema_id] for ch in summary.channels.values()}
        assert all(s.encoding == "jsonschema" for s in schemas.values())
        assert all(ch.message_encoding == "json" for ch in summary.channels.values())
        validators = {t: jsonschema.Draft202012Validator(json.loads(s.data))
                      for t, s in schemas.items()}
        out: dict[str, list[tuple[int, dict]]] = {t: [] for t in schemas}
        for _schema, channel, message in reader.iter_messages():
            data = json.loads(message.data)
            validators[channel.topic].validate(data)
            out[channel.topic].append((message.log_time, data))
    return {t: s.name for t, s in schemas.items()}, out


def test_every_channel_has_a_schema_foxglove_names_where_they_fit(flown: tuple[Path, Path]) -> None:
    path = flown[0]
    names, messages = _messages(path)
    assert {t: names[t] for t in FOXGLOVE} == FOXGLOVE
    assert set(names) >= PROJECT
    assert all(names[t].startswith("homing.") for t in PROJECT)
    for topic in PROJECT | set(FOXGLOVE):
        if topic != "/homing/transitions" and topic != "/homing/gimbal":
            assert messages[topic], topic
    # Every JSON schema is itself valid JSON Schema.
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        for s in summary.schemas.values():
            jsonschema.Draft202012Validator.check_schema(json.loads(s.data))


def test_channel_rates_at_the_defaults(flown: tuple[Path, Path]) -> None:
    """50 Hz ticks for 3 s: the control quantities at 5 Hz, the scene at 2 Hz (the rates the
    size per hour was measured at)."""
    path = flown[0]
    _, messages = _messages(path)
    ticks = round(SECONDS * 50)
    assert len(messages["/homing/accel"]) == ticks // 10
    assert len(messages["/homing/field"]) == ticks // 10
    assert len(messages["/homing/state"]) == ticks // 10
    assert len(messages["/homing/scene"]) == ticks // 25
    times = [t for t, _ in messages["/homing/accel"]]
    assert times == sorted(times)
    assert all(abs((b - a) / 1e9 - 0.2) < 0.021 for a, b in itertools.pairwise(times))


def _rotate(q: dict, v: np.ndarray) -> np.ndarray:
    """v rotated by the unit quaternion q (x, y, z, w), by the textbook formula."""
    u = np.array([q["x"], q["y"], q["z"]])
    w = q["w"]
    return 2 * (u @ v) * u + (w * w - u @ u) * v + 2 * w * np.cross(u, v)


def test_the_cone_and_the_rays_are_where_the_bearings_say(flown: tuple[Path, Path]) -> None:
    path = flown[0]
    _, messages = _messages(path)
    tracked = messages["/homing/bearings/tracked"][-1][1]
    scene = next(m for t, m in reversed(messages["/homing/scene"]))
    by_id = {e["id"]: e for e in scene["entities"]}
    cone = by_id["cone"]["cylinders"][0]
    assert by_id["cone"]["frame_id"] == "vehicle_ned"
    # The cone: apex at the vehicle, axis along the camera axis (the tracked bearings' mean
    # direction here, the gimbal aim), full FOV 90 deg of the default mission.
    axis = _rotate(cone["pose"]["orientation"], np.array([0.0, 0.0, 1.0]))
    centre = np.array([cone["pose"]["position"][k] for k in "xyz"])
    length = cone["size"]["z"]
    assert np.allclose(centre, axis * length / 2, atol=2e-3)
    assert cone["bottom_scale"] == 0.0 and cone["top_scale"] == 1.0
    assert math.isclose(cone["size"]["x"] / 2 / length, math.tan(math.radians(45.0)), rel_tol=1e-3)
    b = np.array([[v[k] for k in "xyz"] for v in tracked["bearings"]])
    mean = b.sum(axis=0) / np.linalg.norm(b.sum(axis=0))
    assert float(axis @ mean) > math.cos(math.radians(5.0))
    # The rays: from the vehicle to 5 m along each bearing, in the tracked channel's order.
    pts = by_id["tracked"]["lines"][0]["points"]
    tips = np.array([[p[k] for k in "xyz"] for p in pts[1::2]])
    assert np.allclose([[p[k] for k in "xyz"] for p in pts[0::2]], 0.0)
    assert np.allclose(tips / 5.0, b, atol=2e-3)
    # The transform puts NED under Foxglove's z-up world: down is -z, north is +y.
    tf = messages["/tf"][0][1]
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "vehicle_ned")
    assert np.allclose(_rotate(tf["rotation"], np.array([0.0, 0.0, 1.0])), [0, 0, -1], atol=1e-9)
    assert np.allclose(_rotate(tf["rotation"], np.array([1.0, 0.0, 0.0])), [0, 1, 0], atol=1e-9)


def test_the_events_are_foxglove_log_messages_and_transitions(flown: tuple[Path, Path]) -> None:
    path, jsonl = flown
    _, messages = _messages(path)
    records = [json.loads(line) for line in jsonl.read_text().splitlines()]
    # The JSONL keeps its two kinds of line, every event with a name and a time (scripts
    # written for the format before the header line read it unchanged).
    assert {r["kind"] for r in records} == {"tick", "event"}
    assert all("event" in r and "t" in r for r in records if r["kind"] == "event")
    assert records[0]["event"] == "header" and records[0]["landmark_ids"] == ["A", "B", "C"]
    # The header is the MCAP file's metadata, not an event.
    events = [r for r in records if r["kind"] == "event" and r["event"] != "header"]
    states = [r for r in events if r["event"] == "state"]
    assert states  # the fake flight leaves WAIT_LINK
    logs = messages["/homing/events"]
    assert [m["name"] for _, m in logs] == [r["event"] for r in events]
    assert all(m["level"] in (1, 2, 3, 4, 5) for _, m in logs)
    trans = messages["/homing/transitions"]
    assert [(m["from"], m["to"]) for _, m in trans] == [(r["from"], r["to"]) for r in states]
    assert [t for t, _ in trans] == [round(r["t"] * 1e9) for r in states]


def test_the_arrival_channel_carries_what_the_test_read(flown: tuple[Path, Path]) -> None:
    """The default mission (no inertial filter): the reported velocity (still, the fake
    link's), no every-tick speed given, no 1-sigma; null on the ticks the test was not fed."""
    path, jsonl = flown
    _, messages = _messages(path)
    ticks = {round(r["t"] * 1e9): r["arrival"] for r in map(json.loads, jsonl.read_text().splitlines())
             if r["kind"] == "tick"}
    arrivals = messages["/homing/arrival"]
    assert len(arrivals) == round(SECONDS * 50) // 10
    fed = 0
    for t, m in arrivals:
        a = ticks[t]
        if a["velocity"] is None:
            assert m["velocity"] is None and m["speed"] is None
        else:
            fed += 1
            assert m["velocity"] == {"x": 0.0, "y": 0.0, "z": 0.0} and m["speed"] == 0.0
        assert m["tick_speed"] is None and m["fallback"] is False
        assert m["velocity_sigma"] is None
    assert fed >= len(arrivals) - 1  # HOMING from the second tick


def test_an_arrival_record_converts_with_and_without_the_new_fields(tmp_path: Path) -> None:
    """``homing log --to-mcap``: a record with what the test read (the inertial filter
    running, then fallen back) keeps it, rounded; a log from before has them null (its
    ``fallback`` too: not known), and a velocity with a null component is null; every message
    valid against homing.Arrival."""
    from companion.logs.convert import jsonl_to_mcap  # noqa: PLC0415

    base = {"condition": False, "max_abs_delta": 0.01, "window_s": 0.5}
    arrivals = [
        {**base, "velocity": [0.12, 0.0, -0.0300004], "speed": 0.1236932, "tick_speed": 0.1736932,
         "fallback": False, "velocity_sigma": 0.05},
        {**base, "velocity": [0.3, 0.4, 0.0], "speed": 0.5, "tick_speed": None, "fallback": True,
         "velocity_sigma": None},
        base,  # an old log's
        {**base, "velocity": [None, 0.0, 0.0], "speed": None, "tick_speed": None,
         "fallback": False, "velocity_sigma": None},  # a NaN in the velocity (written null)
    ]
    src = tmp_path / "old.jsonl"
    src.write_text("".join(json.dumps({"kind": "tick", "t": 1.8e9 + k, "state": "HOMING",
                                       "action": "accel", "loop_ms": 0.5, "arrival": a}) + "\n"
                           for k, a in enumerate(arrivals)))
    jsonl_to_mcap(src, tmp_path / "old.mcap")
    _, messages = _messages(tmp_path / "old.mcap")  # validated against the channel's schema
    got = [m for _, m in messages["/homing/arrival"]]
    assert [{k: m[k] for k in base} for m in got] == [base] * 4  # the existing fields unchanged
    new = ("velocity", "speed", "tick_speed", "fallback", "velocity_sigma")
    assert [{k: m[k] for k in new} for m in got] == [
        {"velocity": {"x": 0.12, "y": 0.0, "z": -0.03}, "speed": 0.1237, "tick_speed": 0.1737,
         "fallback": False, "velocity_sigma": 0.05},
        {"velocity": {"x": 0.3, "y": 0.4, "z": 0.0}, "speed": 0.5, "tick_speed": None,
         "fallback": True, "velocity_sigma": None},
        dict.fromkeys(new),
        {**dict.fromkeys(new), "fallback": False},
    ]


def test_a_tick_whose_velocity_had_a_nan_converts_without_a_velocity_message(
        tmp_path: Path) -> None:
    """The JSONL writes a non-finite float as null: a tick whose reported velocity held a NaN
    converts, with no /homing/velocity message for it (the ticks around it keep theirs), and
    the conversion goes on to the end."""
    from companion.logs.convert import jsonl_to_mcap  # noqa: PLC0415

    velocities = [[0.3, 0.4, 0.0], [None, 0.0, 0.0], [0.0, 0.0, 1.0]]
    src = tmp_path / "nan.jsonl"
    src.write_text("".join(json.dumps({"kind": "tick", "t": 1.8e9 + k, "state": "HOMING",
                                       "action": "accel", "loop_ms": 0.5, "velocity": v}) + "\n"
                           for k, v in enumerate(velocities)))
    jsonl_to_mcap(src, tmp_path / "nan.mcap")
    _, messages = _messages(tmp_path / "nan.mcap")
    got = [m for _, m in messages["/homing/velocity"]]
    assert [m["speed"] for m in got] == [0.5, 1.0]
