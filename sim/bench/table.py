"""Aggregation of bench episodes into the table rows of ``homing bench`` (issue 6, part 1).

One row per controller and condition (camera noise, dropout, the
autopilot's errors on or off), over every world and start of the bench:

- ``arrival_rate``: share of episodes with ``arrived`` (docs/interfaces.md,
  truth within ``arrival_radius_m`` at < 0.2 m/s for 1 s);
- ``fov_violation_share``: share of episodes with ``fov_violations`` > 0;
- ``median_time_s``, ``p90_time_s``: of ``time_to_arrival_s`` over the
  arrived episodes (None if none arrived);
- ``median_time_0p1m_s``: of ``time_to_0p1m_s`` over the episodes that came
  within 0.1 m;
- ``path_ratio``: median of ``path_length_m / straight_line_m`` over the
  arrived episodes;
- ``median_final_error_m``: median ``final_error_m`` over all episodes;
- ``declared_rate``: share of episodes whose companion declared arrival (its own
  bearing-only verdict); ``max_declaration_error_m``: the farthest from home a
  declaration was (the truth at that instant; None if none declared);
  ``max_declaration_speed_m_s``: the fastest the vehicle moved (truth) when one was made
  (metric ``speed_at_declaration_m_s``; None if none declared or none recorded it);
- ``floor_ratio``: median over the arrived episodes of
  ``time_to_arrival_s / floor_time_s(straight_line_m)``, the time a straight
  flight limited by the mission's ``control.max_accel`` and
  ``control.max_speed`` would need (:func:`floor_time_s`); 1 is the physical
  limit, larger is slower;
- what the speed costs (issue 13), medians over all episodes of each episode's peak:
  ``median_max_speed_mps``, ``median_max_accel_mps2`` (commanded) and
  ``median_max_tilt_deg`` (the tilt the commands ask, :func:`sim.lockstep.metrics.tilt_deg`);
  ``safety_share``: share of episodes in which the safety filter acted;
- the FOV in depth (issue 13's harsh bench): ``median_frames_out`` (frames with a
  landmark outside the cone, median over the violating episodes) and
  ``max_fov_excess_deg`` (the worst violation's depth over every episode: how far a
  landmark lay outside the cone); where the bench computes recoverability
  (:mod:`sim.lockstep.recoverability`), ``recoverable_episodes`` and
  ``fov_violation_share_recoverable`` (share of the recoverable episodes with a violation;
  None elsewhere), ``max_fov_excess_deg_recoverable`` (the worst depth over them) and
  ``fov_violation_share_unrecoverable`` (the share over the others); with the bench's
  ``recoverability_camera: tracked`` these follow the per-episode label on the camera as
  built, and ``recoverable_truth_episodes`` with ``fov_violation_share_recoverable_truth``
  give the same on the truth label.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

ROW_COLUMNS = (
    "controller",
    "noise_deg",
    "dropout",
    "vehicle_errors",
    "episodes",
    "arrival_rate",
    "declared_rate",
    "max_declaration_error_m",
    "max_declaration_speed_m_s",
    "fov_violation_share",
    "median_time_s",
    "p90_time_s",
    "median_time_0p1m_s",
    "path_ratio",
    "median_final_error_m",
    "floor_ratio",
    "median_max_speed_mps",
    "median_max_accel_mps2",
    "median_max_tilt_deg",
    "safety_share",
    "median_frames_out",
    "max_fov_excess_deg",
    "recoverable_episodes",
    "fov_violation_share_recoverable",
    "max_fov_excess_deg_recoverable",
    "fov_violation_share_unrecoverable",
    "recoverable_truth_episodes",
    "fov_violation_share_recoverable_truth",
)
"""Keys of every row of the table and of ``--json`` ``rows``."""


def floor_time_s(distance_m: float, max_accel_m_s2: float, max_speed_m_s: float) -> float:
    """Rest-to-rest time of a straight flight under an acceleration and a speed limit.

    Accelerate at ``max_accel``, cruise at ``max_speed`` if the distance allows,
    decelerate at ``max_accel``: ``d / v + v / a`` when ``d >= v^2 / a``, else the
    triangular profile ``2 sqrt(d / a)``.

    Parameters
    ----------
    distance_m
        Straight-line distance, m (>= 0).
    max_accel_m_s2
        Acceleration limit, m/s^2 (> 0).
    max_speed_m_s
        Speed limit, m/s (> 0).

    Returns
    -------
    float
        Seconds.
    """
    d = max(0.0, float(distance_m))
    a = float(max_accel_m_s2)
    v = float(max_speed_m_s)
    if d >= v * v / a:
        return d / v + v / a
    return 2.0 * math.sqrt(d / a)


@dataclass(frozen=True, slots=True)
class EpisodeCase:
    """What one bench episode varies, for grouping and for ``--json`` episodes.

    Attributes
    ----------
    world : str
        World file name.
    start_index : int
        Index of the seeded random start in the world's list.
    controller : str
        Controller name (:func:`sim.bench.peers.law_factory`).
    noise_deg, dropout : float
        Camera condition.
    seed : int
        Noise seed of the episode (the same for every controller of a start and condition).
    max_accel_m_s2, max_speed_m_s : float
        The mission's limits, for the floor time.
    vehicle_errors : bool
        The world's autopilot errors (velocity-estimate bias, acceleration scale and
        offset) on, or off (``EpisodeSpec.perfect_vehicle``).
    recoverable : bool | None
        Whether the start can be saved (:mod:`sim.lockstep.recoverability`: a witness
        clears the cone's edge by the bench's ``recoverable_margin_deg``); None where the
        bench does not compute it.
    recovery_margin_deg : float | None
        The best witness's margin, degrees (negative: none found).
    recoverable_truth : bool | None
        With the bench's ``recoverability_camera: tracked``, the label on the truth camera
        (``recoverable`` is then the witness replayed through the companion's camera, tracker
        and aim, on this episode's noise draw); None otherwise.
    """

    world: str
    start_index: int
    controller: str
    noise_deg: float
    dropout: float
    seed: int
    max_accel_m_s2: float
    max_speed_m_s: float
    vehicle_errors: bool = True
    recoverable: bool | None = None
    recovery_margin_deg: float | None = None
    recoverable_truth: bool | None = None

    @property
    def key(self) -> tuple[str, int, str, float, float, bool]:
        """What makes an episode unique within a bench (merging refuses duplicates)."""
        return (self.world.rsplit("/", 1)[-1], self.start_index, self.controller,
                self.noise_deg, self.dropout, self.vehicle_errors)


def _median(values: Sequence[float]) -> float | None:
    return float(np.median(values)) if values else None


def _p90(values: Sequence[float]) -> float | None:
    return float(np.percentile(values, 90)) if values else None


def _round(x: float | None, digits: int = 3) -> float | None:
    return None if x is None else round(x, digits)


def summarise(cases: Sequence[EpisodeCase], metrics: Sequence[dict[str, Any]],
              controllers: Sequence[str]) -> list[dict[str, Any]]:
    """One row (keys :data:`ROW_COLUMNS`) per controller and condition, in bench order.

    Parameters
    ----------
    cases, metrics
        The episodes' cases and their metrics (docs/interfaces.md), same order.
    controllers
        Controller names in the order the rows should follow.
    """
    groups: dict[tuple[str, float, float, bool], list[int]] = {}
    for n, case in enumerate(cases):
        groups.setdefault((case.controller, case.noise_deg, case.dropout, case.vehicle_errors),
                          []).append(n)
    order = {name: i for i, name in enumerate(controllers)}
    rows = []
    for key in sorted(groups, key=lambda k: (order.get(k[0], len(order)), not k[3], k[1], k[2])):
        idx = groups[key]
        ms = [metrics[n] for n in idx]
        arrived = [n for n in idx if metrics[n]["arrived"]]
        times = [float(metrics[n]["time_to_arrival_s"]) for n in arrived]
        t01 = [float(m["time_to_0p1m_s"]) for m in ms if m["time_to_0p1m_s"] is not None]
        paths = [float(metrics[n]["path_length_m"]) / float(metrics[n]["straight_line_m"])
                 for n in arrived if metrics[n]["straight_line_m"]]
        floors = []
        for n in arrived:
            c = cases[n]
            floor = floor_time_s(float(metrics[n]["straight_line_m"]), c.max_accel_m_s2,
                                 c.max_speed_m_s)
            if floor > 0.0:
                floors.append(float(metrics[n]["time_to_arrival_s"]) / floor)
        finals = [float(m["final_error_m"]) for m in ms if m["final_error_m"] is not None]
        declared = [float(m["error_at_declaration_m"]) for m in ms if m["declared_arrived"]
                    and m["error_at_declaration_m"] is not None]
        declared_speed = [float(m["speed_at_declaration_m_s"]) for m in ms
                          if m["declared_arrived"] and m.get("speed_at_declaration_m_s") is not None]
        violating = [m for m in ms if m["fov_violations"] > 0]
        rec = [metrics[n] for n in idx if cases[n].recoverable]
        unrec = [metrics[n] for n in idx if cases[n].recoverable is False]
        rec_excess = [float(m["max_fov_excess_deg"]) for m in rec
                      if m.get("max_fov_excess_deg") is not None]
        known = any(cases[n].recoverable is not None for n in idx)
        truth_known = any(cases[n].recoverable_truth is not None for n in idx)
        rec_truth = [metrics[n] for n in idx if cases[n].recoverable_truth]
        excess = [float(m["max_fov_excess_deg"]) for m in ms if m.get("max_fov_excess_deg")
                  is not None]
        rows.append({
            "controller": key[0],
            "noise_deg": key[1],
            "dropout": key[2],
            "vehicle_errors": key[3],
            "episodes": len(idx),
            "arrival_rate": round(len(arrived) / len(idx), 4),
            "declared_rate": round(sum(1 for m in ms if m["declared_arrived"]) / len(idx), 4),
            "max_declaration_error_m": _round(max(declared) if declared else None, 4),
            "max_declaration_speed_m_s": _round(max(declared_speed) if declared_speed else None,
                                                4),
            "fov_violation_share": round(sum(1 for m in ms if m["fov_violations"] > 0) / len(idx), 4),
            "median_time_s": _round(_median(times), 2),
            "p90_time_s": _round(_p90(times), 2),
            "median_time_0p1m_s": _round(_median(t01), 2),
            "path_ratio": _round(_median(paths)),
            "median_final_error_m": _round(_median(finals), 4),
            "floor_ratio": _round(_median(floors), 2),
            "median_max_speed_mps": _round(_median([float(m["max_speed_mps"]) for m in ms
                                                    if m.get("max_speed_mps") is not None]), 2),
            "median_max_accel_mps2": _round(_median([float(m["max_accel_cmd_mps2"]) for m in ms
                                                     if m.get("max_accel_cmd_mps2") is not None]),
                                            2),
            "median_max_tilt_deg": _round(_median([float(m["max_tilt_deg"]) for m in ms
                                                   if m.get("max_tilt_deg") is not None]), 1),
            "safety_share": round(sum(1 for m in ms if m.get("safety_ticks", 0) > 0) / len(idx),
                                  4),
            "median_frames_out": _round(_median([float(m["fov_violations"]) for m in violating]),
                                        1),
            "max_fov_excess_deg": _round(max(excess) if excess else None, 2),
            "recoverable_episodes": len(rec) if known else None,
            "fov_violation_share_recoverable": (
                round(sum(1 for m in rec if m["fov_violations"] > 0) / len(rec), 4)
                if known and rec else None),
            "max_fov_excess_deg_recoverable": (_round(max(rec_excess), 2)
                                               if known and rec_excess else None),
            "fov_violation_share_unrecoverable": (
                round(sum(1 for m in unrec if m["fov_violations"] > 0) / len(unrec), 4)
                if known and unrec else None),
            "recoverable_truth_episodes": len(rec_truth) if truth_known else None,
            "fov_violation_share_recoverable_truth": (
                round(sum(1 for m in rec_truth if m["fov_violations"] > 0) / len(rec_truth), 4)
                if truth_known and rec_truth else None),
        })
    return rows


_HEADERS = (
    ("controller", "controller", 13, "s"),
    ("noise_deg", "noise", 6, "g"),
    ("dropout", "drop", 5, "g"),
    ("vehicle_errors", "errors", 6, "s"),
    ("episodes", "n", 5, "d"),
    ("arrival_rate", "arrive", 7, ".1%"),
    ("declared_rate", "declare", 7, ".1%"),
    ("max_declaration_error_m", "maxdecl", 7, ".3f"),
    ("max_declaration_speed_m_s", "vdecl", 6, ".3f"),
    ("fov_violation_share", "FOVviol", 8, ".1%"),
    ("median_time_s", "T50[s]", 7, ".1f"),
    ("p90_time_s", "T90[s]", 7, ".1f"),
    ("median_time_0p1m_s", "T0.1m", 7, ".1f"),
    ("path_ratio", "path/L", 7, ".2f"),
    ("median_final_error_m", "err[m]", 7, ".3f"),
    ("floor_ratio", "T/floor", 8, ".2f"),
    ("median_max_speed_mps", "vmax", 5, ".2f"),
    ("median_max_accel_mps2", "amax", 5, ".2f"),
    ("median_max_tilt_deg", "tilt", 5, ".1f"),
    ("safety_share", "safety", 7, ".1%"),
)

_HARSH_HEADERS = (
    ("recoverable_episodes", "n_rec", 6, "d"),
    ("fov_violation_share_recoverable", "viol_rec", 8, ".1%"),
    ("max_fov_excess_deg_recoverable", "depth_rec", 9, ".2f"),
    ("fov_violation_share_unrecoverable", "viol_unrec", 10, ".1%"),
    ("median_frames_out", "frames", 7, ".0f"),
    ("max_fov_excess_deg", "depth", 6, ".2f"),
)

_TRACKED_HEADERS = (
    ("recoverable_truth_episodes", "n_rec_truth", 11, "d"),
    ("fov_violation_share_recoverable_truth", "viol_rec_truth", 14, ".1%"),
)


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a fixed-width text table (``-`` for a missing value); the harsh bench's
    columns (recoverable episodes, their violations, frames out, depth) where it has them."""
    headers: tuple[tuple[str, str, int, str], ...] = _HEADERS
    if any(row.get("recoverable_episodes") is not None for row in rows):
        headers = (*_HEADERS, *_HARSH_HEADERS)
    if any(row.get("recoverable_truth_episodes") is not None for row in rows):
        headers = (*headers, *_TRACKED_HEADERS)
    lines = [" ".join(f"{title:>{width}}" for _, title, width, _ in headers)]
    for row in rows:
        cells = []
        for key, _, width, fmt in headers:
            value = row.get(key)
            if isinstance(value, bool):
                value = "on" if value else "off"
            text = "-" if value is None else format(value, fmt)
            cells.append(f"{text:>{width}}")
        lines.append(" ".join(cells))
    return "\n".join(lines)
