"""The tracker's ablation: the last measured bearing of each landmark, held.

No filtering, no latency compensation, no gating: each landmark's newest
measured bearing is used until it is older than ``hold_s`` (time passed in).
Benchmarks compare it with :mod:`companion.core.tracker` to show what the
filter buys; lockstep can run either.
"""

from __future__ import annotations

import numpy as np

from companion.core.types import BearingFrame, FloatArray, TrackedBearings


class HeldBearings:
    """Newest bearing per landmark id, dropped ``hold_s`` after its capture stamp.

    Parameters
    ----------
    landmark_ids
        The mission's ids; others are ignored.
    hold_s
        How long a bearing outlives its capture stamp.
    """

    def __init__(self, landmark_ids: tuple[str, ...], hold_s: float) -> None:
        self.landmark_ids = landmark_ids
        self.hold_s = hold_s
        self._last: dict[str, tuple[float, FloatArray]] = {}

    def update(self, frame: BearingFrame) -> None:
        """Take a frame's detections (unknown ids ignored)."""
        for det in frame.detections:
            if det.landmark_id in self.landmark_ids:
                self._last[det.landmark_id] = (frame.stamp_s, det.bearing_ned)

    def estimate(self, t_s: float) -> TrackedBearings:
        """Bearings younger than ``hold_s`` at ``t_s``, in mission order."""
        ids: list[str] = []
        rows: list[FloatArray] = []
        for lid in self.landmark_ids:
            got = self._last.get(lid)
            if got is not None and t_s - got[0] <= self.hold_s:
                ids.append(lid)
                rows.append(got[1])
        bearings = np.vstack(rows) if rows else np.zeros((0, 3))
        return TrackedBearings(stamp_s=t_s, landmark_ids=tuple(ids), bearings_ned=bearings)
