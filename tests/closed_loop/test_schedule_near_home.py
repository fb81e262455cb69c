"""The gain schedule's range near home on PX4's twin errors, closed loop (issue 21).

paper_fig3_3d (landmarks 3-3.7 m from home) flown on configs/missions/px4.yaml (PX4's
defaults: acceleration setpoints damped on the inertial velocity, the gains following the
range) with PX4's error profile (the velocity estimate 0.08 m/s off, walking 0.2 m/s over 2 s),
the arrival test off. Before the schedule learnt on the inertial filter's velocity near home,
the report's error passed its parallax gate while the vehicle hovered and the learnt range
ran away (1.6x the truth at arrival, 4-6x after 20-40 s); on this start at 25 s the code before
read 13.5 m for 3.34 m, and the range the gains flew (corrected by the filter's k) 8.3 m, 2.5x:
this test's range clause fails there. Now held near home: the gains' range within 30 % of the
truth (measured 3.78 m for 3.30 m, 1.15x; the schedule's own range 5.76 m, 1.75x, is the
approach's errors-in-variables bias, which k corrects). The speed clause
guards the ringing those stiff gains caused (3 starts, 20-40 s: 0.153 m/s RMS before, 0.002
after, bench/accel_oracle.py --still; this start 0.003 at 15-25 s); this start was still at
15-25 s before too, so it is not the clause that tells the two apart; 0.05 m/s leaves room
for rounding.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.core.gain_schedule import RangeGainSchedule
from companion.core.inertial_velocity import SETTLED_SIGMA_M_S, TrackedInertial
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.error_profiles import with_error_profile
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import load_world
from tests.closed_loop.test_velocity_correction_closed_loop import with_mission

ROOT = Path(__file__).resolve().parents[2]


def test_paper_fig3_3d_on_px4_s_errors_holds_the_range_and_still(
        monkeypatch: pytest.MonkeyPatch) -> None:
    world = load_world(ROOT / "configs" / "worlds" / "paper_fig3_3d.yaml",
                       {"mission": str(ROOT / "configs" / "missions" / "px4.yaml")})
    world = with_mission(with_error_profile(world, "px4"), arrival={"max_speed": 1e-9})
    seen: dict[str, Any] = {}
    step = RangeGainSchedule.step_tracked
    istep = TrackedInertial.step

    def noted(self: RangeGainSchedule, tracked: Any, velocity: Any) -> float:
        seen["schedule"] = self
        return step(self, tracked, velocity)

    def inoted(self: TrackedInertial, tracked: Any, velocity: Any) -> Any:
        seen["inertial"] = self
        return istep(self, tracked, velocity)

    monkeypatch.setattr(RangeGainSchedule, "step_tracked", noted)
    monkeypatch.setattr(TrackedInertial, "step", inoted)
    start = random_starts(world, 1, seed=7)[0]
    r = run_episode(EpisodeSpec(world=world, seed=0, start_m=start, noise_deg=0.0,
                                keep_trace=True, max_time_s=25.0))
    t = np.array(r.trace.t_s)
    p = np.array(r.trace.position_m)
    v = np.diff(p, axis=0) / np.diff(t)[:, None]
    late = t[1:] >= 15.0
    assert float(np.max(np.array(r.trace.distance_m)[1:][late])) < 0.3  # at home
    rms = float(np.sqrt(np.mean(np.sum(v[late] ** 2, axis=1))))
    assert rms < 0.05, rms
    truth = float(1.0 / np.mean(1.0 / np.linalg.norm(world.landmarks_m - p[-1], axis=1)))
    schedule: RangeGainSchedule = seen["schedule"]
    inertial: TrackedInertial = seen["inertial"]
    learnt = schedule.range_m()
    assert learnt is not None
    assert float(inertial.filter.velocity_sigma()) <= SETTLED_SIGMA_M_S
    flown = learnt / float(inertial.filter.x[-1])
    assert abs(flown / truth - 1.0) < 0.3, (learnt, flown, truth)
