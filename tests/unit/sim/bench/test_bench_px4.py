"""The PX4 flavour of the standard bench (configs/bench/standard_mission_px4.yaml): every world
really flies PX4's autopilot errors and a mission with PX4's defaults in force, and the
ArduCopter flavour keeps its own."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from companion.autopilot_defaults import AUTOPILOT_DEFAULTS
from companion.config import ControlConfig, homing_params
from companion.core.measurement import bearings_from
from companion.errors import ConfigError
from sim.bench.command import Bench, load_bench
from sim.lockstep.error_profiles import ERROR_PROFILES, PROFILE_KEYS, with_error_profile
from sim.lockstep.laws import resolve_law
from sim.lockstep.world import load_world, vehicle_model

CONFIGS = Path(__file__).resolve().parents[4] / "configs"
PX4_BENCH = CONFIGS / "bench" / "standard_mission_px4.yaml"
AP_BENCH = CONFIGS / "bench" / "standard_mission.yaml"

# PX4 SITL's SIH quad as measured (docs/sitl.md; the twin world configs/worlds/px4_sih.yaml):
# written out here, not read from the code under test.
PX4_ERRORS = {"drag": 1.0, "velocity_noise": 0.05, "velocity_bias_m_s": 0.08,
              "velocity_bias_walk_m_s": 0.2, "velocity_bias_tau_s": 2.0, "accel_scale": 1.0,
              "accel_offset_m_s2": [0.0, 0.0, 0.3]}


@pytest.fixture(scope="module")
def px4_bench() -> Bench:
    return load_bench(PX4_BENCH, starts_override=1)


def test_the_px4_bench_flies_the_standard_bench_s_worlds_and_conditions(px4_bench: Bench) -> None:
    ap = load_bench(AP_BENCH, starts_override=1)
    assert [w.source for w in px4_bench.worlds] == [w.source for w in ap.worlds]
    for key in ("starts", "start_seed", "min_dist_m", "max_dist_m", "margin_deg", "noise_deg",
                "dropout", "controllers", "seed", "bearing_filter", "tracker_engine"):
        assert getattr(px4_bench.file, key) == getattr(ap.file, key), key
    # The same starts: the flavour changes the autopilot, not the geometry.
    for a, b in zip(px4_bench.starts, ap.starts, strict=True):
        assert np.array_equal(np.array(a), np.array(b))


def test_every_px4_world_carries_px4_s_errors_not_the_world_files(px4_bench: Bench) -> None:
    for world in px4_bench.worlds:
        for key, value in PX4_ERRORS.items():
            assert getattr(world.vehicle, key) == value, (world.source, key)
    # The episodes the engines fly carry those worlds, errors on.
    for spec, case in px4_bench.cases():
        assert spec.world.vehicle.velocity_bias_walk_m_s == 0.2
        assert not spec.perfect_vehicle and case.vehicle_errors


def test_the_px4_velocity_estimate_wanders_as_px4_s_does(px4_bench: Bench) -> None:
    """What the engine builds from a PX4 world: the estimate's error of a vehicle at rest
    spreads about 0.2 m/s per axis (PX4 SITL: 0.13-0.37), ArduCopter's about 0.03; drag 1/s
    and the 0.3 m/s^2 sink reach the vehicle's physics."""
    world = px4_bench.worlds[0]
    ap_world = load_bench(AP_BENCH, starts_override=1).worlds[0]
    spreads = []
    for w in (world, ap_world):
        params, estimate = vehicle_model(w, np.random.default_rng(7))
        errors = []
        for _ in range(3000):  # 120 s at 25 Hz, about 60 correlation times
            estimate.step(0.04)
            errors.append(estimate.report(np.zeros(3)))
        spreads.append(float(np.std(np.array(errors), axis=0).mean()))
        if w is world:
            assert params.drag_per_s == 1.0
            assert params.accel_offset_m_s2 is not None
            assert np.allclose(params.accel_offset_m_s2, [0.0, 0.0, 0.3])
    # OU walk 0.2 m/s (1 sigma) plus 0.05 white: std ~0.206; ~60 independent draws per axis
    # over 3 axes keep the estimate within ~10 %. ArduCopter's: 0.01 walk + 0.02 white.
    assert 0.15 < spreads[0] < 0.26
    assert spreads[1] < 0.05


def test_every_px4_world_flies_px4_s_defaults_with_its_own_truth(px4_bench: Bench) -> None:
    for world in px4_bench.worlds:
        m = world.mission
        origins = dict(m.origins)
        assert m.mavlink.autopilot == "px4", world.source
        # acceleration setpoints damped on the inertial velocity (issue 21, sixth session)
        assert m.mavlink.setpoint == "accel", world.source
        assert m.control.velocity_source == "bearings_inertial", world.source
        for section, keys in AUTOPILOT_DEFAULTS["px4"].items():
            for key, value in keys.items():
                assert getattr(getattr(m, section), key) == value, (world.source, section, key)
                assert origins[f"{section}.{key}"] == "px4 defaults", (world.source, key)
        # The mission's landmarks, home bearings and FOV are the world's truth.
        assert tuple(m.landmark_ids) == world.landmark_ids
        bearings = np.array([m.file.home.bearings[i] for i in world.landmark_ids])
        assert np.allclose(bearings, bearings_from(world.home_m, world.landmarks_m), atol=1e-9)
        assert m.file.fov_deg == world.camera.fov_deg
        # What the lockstep's `mission` law flies: the PX4 gains, not the general ones.
        params = resolve_law("mission").params(homing_params(m))  # type: ignore[attr-defined]
        assert params.gains.accel_gain == AUTOPILOT_DEFAULTS["px4"]["control"]["accel_gain"]
        assert params.gains.damping_per_s == AUTOPILOT_DEFAULTS["px4"]["control"]["damping"]
        assert params.tangential_gain == AUTOPILOT_DEFAULTS["px4"]["field"]["tangential_gain"]


def test_the_px4_defaults_differ_from_what_a_fallback_would_fly() -> None:
    """The check above could not tell PX4's defaults from a fallback if they were equal."""
    ap = load_bench(AP_BENCH, starts_override=1).worlds[0].mission
    px4 = AUTOPILOT_DEFAULTS["px4"]
    assert ap.mavlink.setpoint != "velocity"
    assert (ap.control.accel_gain, ap.control.damping) != (px4["control"]["accel_gain"],
                                                           px4["control"]["damping"])
    general = ControlConfig()
    assert (general.accel_gain, general.damping) != (px4["control"]["accel_gain"],
                                                     px4["control"]["damping"])


def test_the_arducopter_flavour_keeps_its_worlds_errors_and_missions() -> None:
    bench = load_bench(AP_BENCH, starts_override=1)
    default = bench.worlds[0]
    assert default.vehicle.drag == 0.05 and default.vehicle.velocity_bias_m_s == 0.03
    assert default.mission.mavlink.autopilot == "ardupilot"
    assert default.mission_path.name == "default.yaml"
    assert [w.mission_path.name for w in bench.worlds][4:] == ["fig3.yaml"] * 3


def test_the_px4_profile_is_the_twin_world_s_error_model() -> None:
    raw = yaml.safe_load((CONFIGS / "worlds" / "px4_sih.yaml").read_text(encoding="utf-8"))
    for key in PROFILE_KEYS:
        assert raw["vehicle"][key] == ERROR_PROFILES["px4"][key], key
        assert ERROR_PROFILES["px4"][key] == PX4_ERRORS[key], key


def test_a_profile_replaces_the_errors_only(tmp_path: Path) -> None:
    world_file = tmp_path / "w.yaml"
    text = (CONFIGS / "worlds" / "default.yaml").read_text(encoding="utf-8")
    text = text.replace("max_accel: 5.0", "max_accel: 4.0").replace("gust: 0.0", "gust: 0.3")
    text = text.replace("mission: ../missions/default.yaml",
                        f"mission: {CONFIGS / 'missions' / 'default.yaml'}")
    world_file.write_text(text, encoding="utf-8")
    world = load_world(world_file)
    out = with_error_profile(world, "px4")
    assert out.vehicle.max_accel == 4.0 and out.vehicle.gust == 0.3
    assert out.vehicle.velocity_bias_tau_s == 2.0
    assert out.mission == world.mission and np.array_equal(out.landmarks_m, world.landmarks_m)
    with pytest.raises(KeyError, match="unknown error profile 'px5'"):
        with_error_profile(world, "px5")


def _bench(tmp_path: Path, extra: str) -> Path:
    path = tmp_path / "b.yaml"
    path.write_text(f"worlds: [{CONFIGS / 'worlds' / 'default.yaml'}]\ncontrollers: [mission]\n"
                    f"starts: 1\n{extra}", encoding="utf-8")
    return path


@pytest.mark.parametrize(("extra", "key", "reason"), [
    ("error_profile: px5\n", "error_profile", "unknown error profile 'px5'"),
    ("mission: nowhere.yaml\n", "mission", "no such file"),
])
def test_bad_flavour_keys_name_the_key(tmp_path: Path, extra: str, key: str, reason: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_bench(_bench(tmp_path, extra))
    assert f": {key}: " in str(err.value) and reason in str(err.value)


def test_random_worlds_fly_the_bench_s_mission_and_profile(tmp_path: Path) -> None:
    path = _bench(tmp_path, f"random_worlds: 1\nerror_profile: px4\n"
                  f"mission: {CONFIGS / 'missions' / 'px4.yaml'}\n")
    bench = load_bench(path)
    rand = bench.worlds[1]
    assert rand.mission.mavlink.autopilot == "px4" and rand.vehicle.drag == 1.0
    assert tuple(rand.mission.landmark_ids) == rand.landmark_ids
