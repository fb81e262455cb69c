"""The scenario a run flies and the companion's mission for it, checked before anything starts.

The scenario is a world (:func:`sim.lockstep.world.build_world`: every landmark inside the
camera cone at home and start, the mission loaded with the companion's own loader), in NED
metres about the takeoff point (z = 0 is the ground there). The companion's mission is the
world's (home bearings from the truth at home, ``fov_deg`` from the camera, the mission
defaults or ``--mission`` otherwise), with the companion link as ``mavlink.url``, the flavour
as ``mavlink.autopilot``, the run's Zenoh endpoint, then the ``--set KEY=VALUE`` overrides,
validated again (a misspelt key is a :class:`~companion.errors.ConfigError`: exit status 2).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import yaml

from bench.sitl import REPO
from companion.config import build_mission
from companion.core.measurement import bearings_from
from companion.errors import ConfigError
from companion.filedecode import read_yaml
from sim.lockstep.world import DEFAULT_MISSION, World, build_world, mission_overrides

# The runs: 4 landmarks on the ground at the corners of a 12 m square, home 12 m
# above its centre, start 11.5 m from home (4 m higher). NED metres about the takeoff point.
DEFAULT_LANDMARKS = {"NE": [6.0, 6.0, 0.0], "SE": [-6.0, 6.0, 0.0], "SW": [-6.0, -6.0, 0.0],
                     "NW": [6.0, -6.0, 0.0]}
DEFAULT_HOME = [0.0, 0.0, -12.0]
DEFAULT_START = [9.0, -6.0, -16.0]


def apply_set(raw: dict[str, Any], path: list[str], value: Any) -> None:
    """Set the dotted key ``path`` of the mission ``raw`` to ``value`` (missing mappings made)."""
    node = raw
    for part in path[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ConfigError(f"--set {'.'.join(path)}: {part} is not a mapping in the mission")
        node = child
    node[path[-1]] = value


PX4_MISSION = REPO / "configs" / "missions" / "px4.yaml"
"""The base mission for ``--autopilot px4`` without ``--mission``: it says ``autopilot: px4`` and
nothing tuned, so PX4's own defaults fly. configs/missions/default.yaml writes out ArduCopter's
gains (accel_gain 9, damping 2.2), which would override PX4's (a PX4 series flown on it on
2026-12-24 declared 1 of 10 and measured ArduCopter's tuning, not PX4's defaults)."""


def default_mission(autopilot: str) -> Path:
    """The base mission when none is given: the PX4 one for PX4, else the default mission."""
    return PX4_MISSION if autopilot == "px4" else Path(DEFAULT_MISSION)


def build_scenario(args: argparse.Namespace) -> World:
    """The scenario as a World (validated like a world file: cone at home and start, mission)."""
    raw: dict[str, Any] = {}
    if args.world is not None:
        with args.world.open(encoding="utf-8") as fh:
            given = yaml.safe_load(fh) or {}
        raw.update({k: given[k] for k in ("landmarks", "home", "start", "arrival_radius_m") if k in given})
        if "mission" in given and args.mission is None:
            args.mission = (args.world.resolve().parent / given["mission"]).resolve()
        if args.fov_deg is None and isinstance(given.get("camera"), dict):
            args.fov_deg = given["camera"].get("fov_deg")
    raw.setdefault("landmarks", DEFAULT_LANDMARKS)
    raw.setdefault("home", DEFAULT_HOME)
    raw.setdefault("start", DEFAULT_START)
    if args.landmark:
        raw["landmarks"] = dict(args.landmark)
    if args.home is not None:
        raw["home"] = args.home
    if args.start is not None:
        raw["start"] = args.start
    if len(raw["home"]) != 3:
        raise ConfigError("home: the SITL flight needs a 3-D scenario")
    args.start = raw["start"]
    raw["mission"] = str(args.mission or default_mission(args.autopilot))
    raw["camera"] = {"fov_deg": args.fov_deg or 90.0, "rate_hz": args.rate_hz,
                     "noise_deg": args.noise_deg, "dropout": args.dropout,
                     "latency_ms": args.latency_ms, "false_rate": 0.0}
    if getattr(args, "camera", "truth") == "render":  # bench.sitl.render_camera
        raw["camera"]["render"] = {"marker_size_m": args.marker_size_m}
    raw["mavlink"] = {"flavour": args.autopilot}
    raw["max_time_s"] = args.max_time_s
    raw["seed"] = args.seed
    world = build_world(raw, "scenario", REPO)
    args.world_raw = raw
    return world


def build_mission_raw(args: argparse.Namespace, world: World, zenoh_port: int) -> dict[str, Any]:
    """The companion's mission: the base mission file as written (not expanded: a key it leaves
    out stays out, so the companion's own defaults, per autopilot where it has them, apply),
    the world's landmarks, home bearings from the truth and FOV, the run's endpoints and the
    autopilot, then --set."""
    mission = read_yaml(world.mission_path)
    mission.update(mission_overrides(world.landmark_ids, bearings_from(world.home_m, world.landmarks_m),
                                     world.camera.fov_deg))
    link = mission.get("mavlink")
    mission["mavlink"] = {**(link if isinstance(link, dict) else {}), "url": args.companion_url,
                          "autopilot": args.autopilot}
    zen = mission.get("zenoh")
    mission["zenoh"] = {**(zen if isinstance(zen, dict) else {}), "mode": "peer",
                        "connect": [f"tcp/127.0.0.1:{zenoh_port}"], "listen": []}
    for path, value in args.set:
        apply_set(mission, path, value)
    build_mission(mission, "mission (with --set)")  # raises ConfigError naming the key
    return dict(mission)
