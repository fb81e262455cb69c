"""Home-bearing snapshot statistics: frames taken at home -> averaged u_i*, pure.

The vehicle hovers at the home spot while the camera pipeline publishes
frames; each landmark's desired bearing u_i* (docs/configuration.md,
``home.bearings``) is the normalised mean of its unit bearings over the
window::

    m_i = sum_k b_ik / |sum_k b_ik|                 (NED, unit)
    spread_i = sqrt(mean_k angle(b_ik, m_i)^2)      (RMS angle about the mean)

A snapshot is accepted only when it describes one place: every required
landmark was seen in at least ``min_seen_fraction`` of the frames and in at
least ``min_frames`` of them, and every spread is below ``max_spread_rad``.
Camera noise of sigma per axis gives a spread of about sigma * sqrt(2) (0.42
deg for the simulator's 0.3 deg); a vehicle drifting at 0.5 m/s 15 m from the
landmarks sweeps about 1 deg/s, so a 1 deg limit over a few seconds tells a
hover from a drift. The mean's own error is about spread / sqrt(frames).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from companion.core.types import BearingFrame, FloatArray


@dataclass(frozen=True, slots=True)
class SnapshotCriteria:
    """When a snapshot is accepted.

    Attributes
    ----------
    max_spread_rad : float
        Largest RMS angle of a landmark's bearings about their mean, rad.
    min_seen_fraction : float
        A required landmark must be in at least this fraction of the frames (0..1].
    min_frames : int
        ... and in at least this many frames.
    """

    max_spread_rad: float = math.radians(1.0)
    min_seen_fraction: float = 0.5
    min_frames: int = 5


@dataclass(frozen=True, slots=True)
class LandmarkStats:
    """One landmark over the snapshot window.

    Attributes
    ----------
    landmark_id : str
        The camera pipeline's id.
    frames_seen : int
        Frames in which it was detected.
    spread_rad : float
        RMS angle of its bearings about ``bearing_ned``, rad (nan if never seen).
    bearing_ned : FloatArray
        Normalised mean of its unit bearings, NED, shape (3,) (zeros if never seen).
    """

    landmark_id: str
    frames_seen: int
    spread_rad: float
    bearing_ned: FloatArray


@dataclass(frozen=True, slots=True)
class SnapshotResult:
    """The outcome of a snapshot.

    Attributes
    ----------
    frames : int
        Frames received in the window (with or without detections).
    stats : tuple[LandmarkStats, ...]
        The required landmarks, in the order they were required (or first seen).
    refusal : str | None
        None if accepted; else one line saying why not.
    ignored : tuple[str, ...]
        Ids seen but not required (ignored, as the companion ignores unknown ids).
    """

    frames: int
    stats: tuple[LandmarkStats, ...]
    refusal: str | None
    ignored: tuple[str, ...] = field(default=())

    @property
    def accepted(self) -> bool:
        """True when the bearings may be written as the home."""
        return self.refusal is None

    @property
    def landmark_ids(self) -> tuple[str, ...]:
        """The ids of :attr:`stats`, in order."""
        return tuple(s.landmark_id for s in self.stats)

    def bearings(self) -> dict[str, FloatArray]:
        """id -> averaged unit bearing u_i* (NED), in order."""
        return {s.landmark_id: s.bearing_ned for s in self.stats}


def _stats(landmark_id: str, rows: list[FloatArray]) -> LandmarkStats:
    if not rows:
        return LandmarkStats(landmark_id, 0, math.nan, np.zeros(3))
    b = np.vstack(rows)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    total = b.sum(axis=0)
    norm = float(np.linalg.norm(total))
    if norm < 1e-9:  # bearings cancel out: no direction at all
        return LandmarkStats(landmark_id, len(rows), math.pi, np.zeros(b.shape[1]))
    mean = total / norm
    # atan2(|b x m|, b.m) is accurate for small angles, where acos(b.m) is not.
    cross = np.linalg.norm(np.cross(b, mean), axis=1) if b.shape[1] == 3 else np.abs(
        b[:, 0] * mean[1] - b[:, 1] * mean[0])
    angles = np.arctan2(cross, b @ mean)
    spread = float(np.sqrt(np.mean(angles**2)))
    return LandmarkStats(landmark_id, len(rows), spread, mean)


def summarise_snapshot(
    frames: Iterable[BearingFrame],
    landmark_ids: Sequence[str] | None = None,
    criteria: SnapshotCriteria | None = None,
) -> SnapshotResult:
    """Average the bearings of ``frames`` per landmark and decide if they form a home.

    Parameters
    ----------
    frames
        The frames received during the window, bearings in NED (any order).
    landmark_ids
        Ids that must be in the snapshot, in the order to report them; other ids
        are ignored. None: every id seen, in the order first seen.
    criteria
        Acceptance thresholds (default :class:`SnapshotCriteria`).

    Returns
    -------
    SnapshotResult
        Per-landmark stats; ``refusal`` names the first rule broken: no frames, no
        landmark, a landmark seen too rarely (all such listed), or a spread too large
        (the vehicle is moving, or the camera is noisier than the limit).
    """
    crit = criteria or SnapshotCriteria()
    frame_list = list(frames)
    rows: dict[str, list[FloatArray]] = {}
    for frame in frame_list:
        for det in frame.detections:
            rows.setdefault(det.landmark_id, []).append(np.asarray(det.bearing_ned, dtype=np.float64))
    wanted = list(dict.fromkeys(landmark_ids)) if landmark_ids is not None else list(rows)
    stats = tuple(_stats(lid, rows.get(lid, [])) for lid in wanted)
    ignored = tuple(lid for lid in rows if lid not in set(wanted))
    n = len(frame_list)

    def result(refusal: str | None) -> SnapshotResult:
        return SnapshotResult(frames=n, stats=stats, refusal=refusal, ignored=ignored)

    if n == 0:
        return result("no bearings frame received in the window (is the camera pipeline "
                      "publishing on this key and endpoint?)")
    if not wanted:
        return result(f"no landmark detected in {n} frame(s)")
    need = max(crit.min_frames, math.ceil(crit.min_seen_fraction * n - 1e-9))
    rare = [s for s in stats if s.frames_seen < need]
    if rare:
        seen = ", ".join(f"{s.landmark_id} in {s.frames_seen}" for s in rare)
        return result(f"landmark(s) not seen often enough: {seen} of {n} frames "
                      f"(need >= {need})")
    wide = [s for s in stats if not s.spread_rad < crit.max_spread_rad]
    if wide:
        worst = max(wide, key=lambda s: s.spread_rad)
        return result(
            f"bearings not steady: {worst.landmark_id} spread {math.degrees(worst.spread_rad):.2f} "
            f"deg RMS > {math.degrees(crit.max_spread_rad):g} deg (is the vehicle moving? hover "
            "still at home, or raise --max-spread-deg for a noisy camera)"
        )
    return result(None)
