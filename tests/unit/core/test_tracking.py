"""The tracker factory: ``tracker.engine`` picks the engine, through the mission and the lockstep.

A factory that ignored ``stacked`` would leave every engine comparison green (filterpy
against filterpy), so the type the factory builds is checked here, at each entry: the
function, the mission's ``tracker`` section, and the lockstep's bearing source.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import msgspec
import pytest

from companion.config import load_mission
from companion.core.bearing_hold import HeldBearings
from companion.core.stacked_tracker import StackedBearingTracker
from companion.core.tracker import BearingTracker
from companion.core.tracking import make_tracker, tracker_from_config
from sim.lockstep.engine import EpisodeSpec, make_bearing_source
from sim.lockstep.world import World, load_world
from tests.conftest import CONFIGS

ENGINES = {"filterpy": BearingTracker, "stacked": StackedBearingTracker}


@pytest.mark.parametrize("engine", ENGINES)
def test_make_tracker_builds_the_named_engine_with_its_settings(engine: str) -> None:
    tracker = make_tracker(("A", "B"), noise_deg=0.8, hold_s=0.45, engine=engine)

    assert type(tracker) is ENGINES[engine]
    assert tracker.landmark_ids == ("A", "B")
    assert tracker.noise_rad == pytest.approx(math.radians(0.8))  # type: ignore[attr-defined]
    assert tracker.hold_s == 0.45  # type: ignore[attr-defined]


def test_make_tracker_default_is_stacked_and_unknown_engine_is_refused() -> None:
    assert type(make_tracker(("A",), 0.5, 0.3)) is StackedBearingTracker
    with pytest.raises(ValueError, match="unknown tracker engine 'stacke'"):
        make_tracker(("A",), 0.5, 0.3, "stacke")


@pytest.mark.parametrize("engine", ENGINES)
def test_tracker_from_config_follows_the_missions_engine(engine: str) -> None:
    mission = load_mission(CONFIGS / "missions" / "default.yaml",
                           overrides={"tracker": {"engine": engine, "noise_deg": 0.7,
                                                  "hold_s": 0.2}})

    tracker = tracker_from_config(mission.landmark_ids, mission.tracker)

    assert type(tracker) is ENGINES[engine]
    assert tracker.landmark_ids == mission.landmark_ids
    assert tracker.noise_rad == pytest.approx(math.radians(0.7))  # type: ignore[attr-defined]
    assert tracker.hold_s == 0.2  # type: ignore[attr-defined]


def test_a_mission_without_tracker_engine_gets_the_stacked_engine() -> None:
    mission = load_mission(CONFIGS / "missions" / "default.yaml")

    assert mission.tracker.engine == "stacked"
    assert type(tracker_from_config(mission.landmark_ids, mission.tracker)) is StackedBearingTracker


_IMPORTS = """
import sys
from companion.app import Companion
from companion.config import load_mission
from companion.core.tracking import tracker_from_config
m = load_mission(sys.argv[1], overrides={"tracker": {"engine": sys.argv[2]}})
assert type(tracker_from_config(m.landmark_ids, m.tracker)).__name__ == sys.argv[3]
print(sorted({n.split(".")[0] for n in sys.modules} & {"filterpy", "scipy"}))
"""


def test_the_stacked_engine_flies_without_importing_filterpy_or_scipy() -> None:
    # A fresh interpreter (this one has imported filterpy for the other tests): the
    # companion's modules and its tracker, built as homing fly builds it. (The filterpy
    # engine imports both when built: the engine tests above build it.)
    mission = str(CONFIGS / "missions" / "default.yaml")
    out = subprocess.run([sys.executable, "-c", _IMPORTS, mission, "stacked", "StackedBearingTracker"],
                         capture_output=True, text=True, check=True, timeout=60)

    assert out.stdout.strip() == "[]"


def _world_with_engine(engine: str) -> World:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    m = world.mission
    tracker = msgspec.structs.replace(m.tracker, engine=engine)
    mission = dataclasses.replace(m, file=msgspec.structs.replace(m.file, tracker=tracker))
    return dataclasses.replace(world, mission=mission)


@pytest.mark.parametrize("mission_engine", ENGINES)
def test_lockstep_bearing_source_is_the_engine_asked_for(mission_engine: str) -> None:
    world = _world_with_engine(mission_engine)

    by_mission = make_bearing_source(EpisodeSpec(world=world))
    by_spec = {e: make_bearing_source(EpisodeSpec(world=world, tracker_engine=e))  # type: ignore[arg-type]
               for e in ENGINES}
    hold = make_bearing_source(EpisodeSpec(world=world, bearing_filter="hold"))

    assert type(by_mission) is ENGINES[mission_engine]
    assert {e: type(t) for e, t in by_spec.items()} == ENGINES
    assert type(hold) is HeldBearings


def test_lockstep_tracker_expects_the_experiments_camera_noise() -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    mission_noise = world.mission.tracker.noise_deg

    louder = make_bearing_source(EpisodeSpec(world=world, noise_deg=mission_noise + 1.5))
    quieter = make_bearing_source(EpisodeSpec(world=world, noise_deg=0.0))
    unmatched = make_bearing_source(EpisodeSpec(world=world, noise_deg=mission_noise + 1.5,
                                                match_tracker_noise=False))

    assert louder.noise_rad == pytest.approx(math.radians(mission_noise + 1.5))  # type: ignore[attr-defined]
    assert quieter.noise_rad == pytest.approx(math.radians(mission_noise))  # type: ignore[attr-defined]
    assert unmatched.noise_rad == pytest.approx(math.radians(mission_noise))  # type: ignore[attr-defined]
