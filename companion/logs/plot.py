"""``homing log --plot PNG``: the flight against time, from any log (needs ``homing[sim]``).

Four panels sharing the time axis (s from the log's start): the distance to home when the
truth is given (log scale), else the angle between v and v* (deg, log scale); the FOV
margin (FOV minus the widest pairwise angle, deg) with the safety filter's margin and the
true cone margin where logged; the acceleration sent (N, E, D, m/s^2) with the law's
nominal magnitude dashed; the supervisor's state as a step line, transitions marked on
every panel. Headless (Agg backend).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from companion.logs.reader import Flight, Series

_PYPLOT = threading.Lock()
"""pyplot keeps global state: one figure at a time from this module."""

STATES = ["WAIT_LINK", "WAIT_MODE", "HOMING", "HOLD", "ARRIVED", "STOPPING", "DONE", "ABORT"]


def _pyplot() -> Any:
    try:
        import matplotlib  # noqa: PLC0415
    except ImportError as exc:
        raise ConfigError("--plot needs matplotlib: pip install 'homing[sim]'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def _xy(s: Series | None, t0: float, pick: Any = float) -> tuple[list[float], list[float]]:
    if s is None:
        return [], []
    xs, ys = [], []
    for t, v in zip(s.t, s.v, strict=True):
        xs.append(t - t0)
        ys.append(float("nan") if v is None else pick(v))
    return xs, ys


def plot_flight(fl: Flight, out: Path, title: str) -> None:
    """Write the figure for ``fl`` to ``out`` (PNG)."""
    plt = _pyplot()
    with _PYPLOT:
        _plot(plt, fl, out, title)


def _plot(plt: Any, fl: Flight, out: Path, title: str) -> None:
    t0 = fl.start_t or 0.0
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    ax = axes[0]
    if fl.truth.get("distance_m") and fl.truth["distance_m"].t:
        ax.semilogy(*_xy(fl.truth["distance_m"], t0), label="distance to home (truth)")
        ax.set_ylabel("m")
    else:
        ax.semilogy(*_xy(fl.series.get("angle_to_home_deg"), t0), label="angle(v, v*)")
        ax.set_ylabel("deg")
    ax.legend(loc="upper right")
    ax = axes[1]
    ax.plot(*_xy(fl.series.get("fov_margin_deg"), t0), label="FOV margin")
    if fl.series.get("safety_margin_deg"):
        ax.plot(*_xy(fl.series.get("safety_margin_deg"), t0), label="safety filter margin")
    if fl.truth.get("cone_margin_deg"):
        ax.plot(*_xy(fl.truth.get("cone_margin_deg"), t0), label="cone margin (truth)")
    ax.axhline(0.0, color="red", lw=0.8)
    ax.set_ylabel("deg")
    ax.legend(loc="upper right")
    ax = axes[2]
    for i, name in enumerate("NED"):
        ax.plot(*_xy(fl.series.get("accel_setpoint"), t0, lambda v, i=i: v[i]), label=f"a_{name} sent")
    ax.plot(*_xy(fl.series.get("accel_nominal"), t0, lambda v: sum(x * x for x in v) ** 0.5),
            "k--", lw=0.8, label="|a| nominal")
    ax.set_ylabel("m/s^2")
    ax.legend(loc="upper right")
    ax = axes[3]
    st = fl.series.get("state") or Series()
    xs = [t - t0 for t in st.t]
    states = [str(v) for v in st.v]
    names = [s for s in STATES if s in states] + sorted({s for s in states if s not in STATES})
    ax.step(xs, [names.index(s) if s in names else float("nan") for s in states], where="post")
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("time from the log's start [s]")
    for t, _frm, _to, _why in fl.transitions:
        for a in axes:
            a.axvline(t - t0, color="grey", lw=0.5, ls=":")
    fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
