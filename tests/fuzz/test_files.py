"""Fuzzing the mission, world, camera and bench file decoders (companion.config,
companion.filedecode, sim.lockstep.world, companion.detect.camera_file, sim.bench.command).

Documents are the shipped files (the real schemas) with random mutations (tests.fuzz.mutate):
wrong types, NaN and infinities, huge numbers, unknown keys, deep nesting, deleted keys, grown
lists; and raw YAML text. The only outcomes allowed: a decoded value whose every number is
finite, or a ConfigError of one line that names the file. Anything else is a bug.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Any

import msgspec
import yaml
from hypothesis import assume, event, given
from hypothesis import strategies as st

from companion.config import MissionFile, build_mission
from companion.detect.camera_file import CameraFile, load_camera
from companion.errors import ConfigError
from companion.filedecode import read_yaml
from sim.bench.command import BenchFile, build_bench
from sim.lockstep.world import WorldFile, build_world
from tests.conftest import CONFIGS
from tests.fuzz.mutate import JUNK, mutated
from tests.fuzz.profile import fuzz

SOURCE = "fuzz.yaml"
MISSION = read_yaml(CONFIGS / "missions" / "default.yaml")
WORLD = read_yaml(CONFIGS / "worlds" / "default.yaml")
CAMERA = read_yaml(CONFIGS / "cameras" / "sim_default.yaml")
CAMERA_FILE_CALIB = read_yaml(CONFIGS / "cameras" / "usb_gimbal.yaml")
# A bench small enough to build in milliseconds: one world, a few starts.
BENCH: dict[str, Any] = {"worlds": ["../worlds/default.yaml"], "controllers": ["robust", "paper"],
                         "starts": 3, "noise_deg": [0.0, 0.5], "dropout": [0.0],
                         "start_speed_m_s": [0.0, 0.5], "edge_deg": None}


def _keys(kind: type[msgspec.Struct]) -> tuple[str, ...]:
    """Every field name of ``kind`` and its nested Structs (added at the wrong level)."""
    names: set[str] = set()
    todo: list[Any] = [kind]
    while todo:
        t = todo.pop()
        if isinstance(t, type) and issubclass(t, msgspec.Struct) and t.__name__ not in names:
            names.add(t.__name__)
            for f in msgspec.structs.fields(t):
                names.add(f.name)
                todo.extend(_struct_args(f.type))
    return tuple(sorted(n for n in names if n[0].islower()))


def _struct_args(tp: Any) -> list[Any]:
    out = [tp]
    for arg in getattr(tp, "__args__", ()) or ():
        out.extend(_struct_args(arg))
    return out


def assert_finite(value: Any, where: str = "") -> None:
    """Every float reachable in a decoded Struct is finite (no NaN or inf got through)."""
    if isinstance(value, float):
        assert math.isfinite(value), f"{where}: {value!r} accepted"
    elif isinstance(value, msgspec.Struct):
        for name in value.__struct_fields__:
            assert_finite(getattr(value, name), f"{where}.{name}")
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            assert_finite(v, f"{where}[{i}]")
    elif isinstance(value, dict):
        for k, v in value.items():
            assert_finite(v, f"{where}.{k}")


def assert_config_error(exc: ConfigError, source: str = SOURCE) -> None:
    text = str(exc)
    assert text.startswith(source), text
    assert "\n" not in text, text


def _decode(build: Any, doc: Any) -> Any:
    try:
        value = build(doc)
    except ConfigError as exc:
        assert_config_error(exc)
        event("ConfigError")
        return None
    event("decoded")
    return value


@fuzz(150)
@given(mutated(MISSION, keys=_keys(MissionFile)))
def test_mission_decoder_returns_a_mission_or_a_config_error(doc: Any) -> None:
    mission = _decode(lambda d: build_mission(d, SOURCE), doc)
    if mission is not None:
        assert_finite(mission.file)
        assert math.isfinite(mission.eps) and mission.eps > 0.0


@fuzz(80)
@given(mutated(WORLD, keys=_keys(WorldFile)))
def test_world_decoder_returns_a_world_or_a_config_error(doc: Any) -> None:
    world = _decode(lambda d: build_world(d, SOURCE, CONFIGS / "worlds"), doc)
    if world is not None:
        assert_finite(world.file)


@fuzz(60)
@given(st.one_of(mutated(CAMERA, keys=_keys(CameraFile)),
                 mutated(CAMERA_FILE_CALIB, keys=_keys(CameraFile))))
def test_camera_decoder_returns_a_setup_or_a_config_error(doc: Any) -> None:
    # load_camera is the decoder (it turns the calibration loader's ValueErrors into one-line
    # ConfigErrors): the document goes through a file beside the shipped calibrations.
    text = _yaml_text(doc)
    assume(text is not None)
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "calibrations").symlink_to(CONFIGS / "cameras" / "calibrations")
        path = Path(tmp) / SOURCE
        path.write_text(text or "", encoding="utf-8")
        try:
            setup = load_camera(path)
        except ConfigError as exc:
            event("ConfigError")
            # The camera file, or the calibration file it names when that is at fault.
            assert str(exc).startswith((str(path), tmp)), str(exc)
            assert "\n" not in str(exc), str(exc)
            return
    event("decoded")
    assert_finite(setup.file)


@fuzz(30)
@given(mutated(BENCH, keys=_keys(BenchFile)))
def test_bench_decoder_returns_a_bench_or_a_config_error(doc: Any) -> None:
    # Sizes that are valid but would take minutes to build (a million starts) are not the
    # decoder's fault: they are kept small here so each example stays quick.
    # (measured: a list of 1,000 worlds, valid, took 45 s to load.)
    if isinstance(doc, dict):
        for key, cap in (("starts", 20), ("random_worlds", 2)):
            if isinstance(doc.get(key), int) and not isinstance(doc.get(key), bool):
                doc[key] = min(doc[key], cap)
        for key in ("worlds", "controllers", "noise_deg", "dropout", "vehicle_errors",
                    "start_directions"):
            if isinstance(doc.get(key), list):
                doc[key] = doc[key][:4]
    bench = _decode(lambda d: build_bench(d, SOURCE, CONFIGS / "bench"), doc)
    if bench is not None:
        assert_finite(bench.file)


YAML_TEXT = st.one_of(
    st.text(max_size=200),
    st.binary(max_size=200).map(lambda b: b.decode("latin-1")),
    st.builds(lambda n: "[" * n + "]" * n, st.sampled_from([10, 100, 300])),
    st.builds(lambda n: "a:\n" + "".join(" " * (i + 1) + "a:\n" for i in range(n)),
              st.sampled_from([10, 200, 400])),
    st.sampled_from(["!!python/object:os.system {}", "a: &x [*x]", "a: !!binary zz", "%YAML 9",
                     "a: 1\na: 2", "? [a]\n: 1", "a: .nan", "- 1", "'", "a: !!float x",
                     "a: !!float ''", "a: !!int ;", "a: !!timestamp 2026-13-45", "a: !!set x",
                     "a: !!binary '\u2603'", "{[1]: 2}", "a: !!bool 2",
                     # nested past Python's recursion limit (PyYAML takes ~3 s to give up)
                     "a: " + "[" * 1100 + "]" * 1100]),
    JUNK.map(lambda v: _yaml_text(v) or "x"),
)


def _yaml_text(value: Any) -> str | None:
    """``value`` as YAML text, or None where PyYAML cannot write it (too deep)."""
    try:
        return yaml.safe_dump(value, allow_unicode=True)
    except (yaml.YAMLError, TypeError, ValueError, OverflowError, RecursionError):
        return None


@fuzz(100)
@given(YAML_TEXT)
def test_yaml_reader_returns_a_mapping_or_a_config_error(text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.yaml"
        path.write_bytes(text.encode("utf-8", "surrogatepass"))
        try:
            raw = read_yaml(path)
        except ConfigError as exc:
            assert_config_error(exc, str(path))
            return
        assert isinstance(raw, dict)
        _decode(lambda d: build_mission(d, SOURCE), raw)
