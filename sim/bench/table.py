"""Aggregation of bench episodes into the table rows of ``homing bench`` (issue 6, part 1).

One row per controller and condition (camera noise, dropout, the
autopilot's errors on or off), over every world and start of the bench:

- ``arrival_rate``: share of episodes with ``arrived`` (CONTRACT section 8,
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
- ``floor_ratio``: median over the arrived episodes of
  ``time_to_arrival_s / floor_time_s(straight_line_m)``, the time a straight
  flight limited by the mission's ``control.max_accel`` and
  ``control.max_speed`` would need (:func:`floor_time_s`); 1 is the physical
  limit, larger is slower.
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
    "fov_violation_share",
    "median_time_s",
    "p90_time_s",
    "median_time_0p1m_s",
    "path_ratio",
    "median_final_error_m",
    "floor_ratio",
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
        The episodes' cases and their metrics (CONTRACT section 8), same order.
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
        rows.append({
            "controller": key[0],
            "noise_deg": key[1],
            "dropout": key[2],
            "vehicle_errors": key[3],
            "episodes": len(idx),
            "arrival_rate": round(len(arrived) / len(idx), 4),
            "declared_rate": round(sum(1 for m in ms if m["declared_arrived"]) / len(idx), 4),
            "max_declaration_error_m": _round(max(declared) if declared else None, 4),
            "fov_violation_share": round(sum(1 for m in ms if m["fov_violations"] > 0) / len(idx), 4),
            "median_time_s": _round(_median(times), 2),
            "p90_time_s": _round(_p90(times), 2),
            "median_time_0p1m_s": _round(_median(t01), 2),
            "path_ratio": _round(_median(paths)),
            "median_final_error_m": _round(_median(finals), 4),
            "floor_ratio": _round(_median(floors), 2),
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
    ("fov_violation_share", "FOVviol", 8, ".1%"),
    ("median_time_s", "T50[s]", 7, ".1f"),
    ("p90_time_s", "T90[s]", 7, ".1f"),
    ("median_time_0p1m_s", "T0.1m", 7, ".1f"),
    ("path_ratio", "path/L", 7, ".2f"),
    ("median_final_error_m", "err[m]", 7, ".3f"),
    ("floor_ratio", "T/floor", 8, ".2f"),
)


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a fixed-width text table (``-`` for a missing value)."""
    lines = [" ".join(f"{title:>{width}}" for _, title, width, _ in _HEADERS)]
    for row in rows:
        cells = []
        for key, _, width, fmt in _HEADERS:
            value = row.get(key)
            if isinstance(value, bool):
                value = "on" if value else "off"
            text = "-" if value is None else format(value, fmt)
            cells.append(f"{text:>{width}}")
        lines.append(" ".join(cells))
    return "\n".join(lines)
