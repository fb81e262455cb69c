"""Episode plot: where the vehicle flew and how the homing went, one PNG.

Top row: the trajectory seen from above (east right, north up) and from the
side (north right, altitude up), with the landmarks (stars), home (green
circle) and start (grey square). Bottom row: the distance to home (log
scale, with the arrival radius), the FOV margin (phi_FOV minus the widest
pairwise angle; below zero a pair no longer fits in the camera) and the
commanded acceleration, each against time. Headless (Agg backend).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim.lockstep.metrics import Trace
from sim.lockstep.world import World

_PYPLOT = threading.Lock()
"""pyplot and matplotlib's mathtext parser keep global state and are not thread-safe: two
demos plotting at once from threads (the end-to-end tests do) failed in mathtext's parser
with a ParseException. One figure at a time."""


def plot_episode(world: World, trace: Trace, metrics: dict[str, Any], out: Path, title: str) -> None:
    """Write the episode figure to ``out`` (PNG). Safe to call from several threads."""
    with _PYPLOT:
        _plot_episode(world, trace, metrics, out, title)


def _plot_episode(world: World, trace: Trace, metrics: dict[str, Any], out: Path, title: str) -> None:
    pos = np.asarray(trace.position_m) if trace.position_m else np.zeros((0, world.dim))
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5))
    top, side = axes[0]
    dist_ax, fov_ax = axes[1]
    lms = world.landmarks_m
    top.plot(lms[:, 1], lms[:, 0], "*", color="tab:purple", ms=12, label="landmarks")
    for lid, p in zip(world.landmark_ids, lms, strict=True):
        top.annotate(lid, (p[1], p[0]), textcoords="offset points", xytext=(5, 5))
    if len(pos):
        top.plot(pos[:, 1], pos[:, 0], color="tab:blue", lw=1.5, label="path")
        top.plot(pos[0, 1], pos[0, 0], "s", color="grey", label="start")
    top.plot(world.home_m[1], world.home_m[0], "o", color="tab:green", ms=9, label="home")
    top.set_xlabel("east [m]")
    top.set_ylabel("north [m]")
    top.set_title("from above")
    top.set_aspect("equal", adjustable="datalim")
    top.legend(loc="best", fontsize=8)
    top.grid(alpha=0.3)
    if world.dim == 3:
        side.plot(lms[:, 0], -lms[:, 2], "*", color="tab:purple", ms=12)
        if len(pos):
            side.plot(pos[:, 0], -pos[:, 2], color="tab:blue", lw=1.5)
            side.plot(pos[0, 0], -pos[0, 2], "s", color="grey")
        side.plot(world.home_m[0], -world.home_m[2], "o", color="tab:green", ms=9)
        side.axhline(0.0, color="saddlebrown", lw=1)
        side.set_xlabel("north [m]")
        side.set_ylabel("altitude [m]")
        side.set_title("from the side (looking east)")
        side.set_aspect("equal", adjustable="datalim")
    else:
        side.plot(trace.t_s, trace.accel_cmd_m_s2, color="tab:red")
        side.set_xlabel("time [s]")
        side.set_ylabel("|command| [m/s²]")
        side.set_title("commanded acceleration / speed")
    side.grid(alpha=0.3)

    dist_ax.semilogy(trace.t_s, np.maximum(trace.distance_m, 1e-3), color="tab:blue")
    dist_ax.axhline(world.file.arrival_radius_m, color="tab:green", ls="--", lw=1,
                    label=f"arrival radius {world.file.arrival_radius_m:g} m")
    if metrics.get("time_to_arrival_s") is not None:
        dist_ax.axvline(metrics["time_to_arrival_s"], color="tab:green", lw=1, label="arrived")
    dist_ax.set_xlabel("time [s]")
    dist_ax.set_ylabel("distance to home [m]")
    dist_ax.legend(loc="best", fontsize=8)
    dist_ax.grid(alpha=0.3, which="both")

    fov_ax.plot(trace.frame_t_s, trace.fov_margin_deg, color="tab:orange", label="FOV margin [deg]")
    fov_ax.axhline(0.0, color="tab:red", lw=1)
    fov_ax.set_xlabel("time [s]")
    fov_ax.set_ylabel("FOV margin [deg]", color="tab:orange")
    if world.dim == 3:
        acc = fov_ax.twinx()
        acc.plot(trace.t_s, trace.accel_cmd_m_s2, color="tab:red", lw=0.8, alpha=0.7)
        acc.set_ylabel("|accel command| [m/s²]", color="tab:red")
    fov_ax.grid(alpha=0.3)

    verdict = "arrived" if metrics.get("arrived") else "did NOT arrive"
    when = metrics.get("time_to_arrival_s")
    fig.suptitle(f"{title}: {verdict}" + (f" in {when:.1f} s" if when is not None else "")
                 + f", final error {metrics.get('final_error_m')} m, "
                 f"FOV violations {metrics.get('fov_violations')}")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
