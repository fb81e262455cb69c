"""The simulator's truth beside a flight log: ``homing demo`` writes ``truth.mcap``.

Channels (frames as in :mod:`companion.logs.scene`)::

    /truth/pose    [foxglove.PoseInFrame]   the vehicle's position, frame ``home_ned``
                                            (NED, m, from home), identity orientation
    /truth/margin  [homing.Margin]          the true FOV margin (FOV minus the widest pair,
                                            deg), the true cone margin (half FOV minus the
                                            widest landmark off the camera axis, deg), the
                                            distance to home (m) and the speed (m/s)
    /truth/scene   [foxglove.SceneUpdate]   the landmarks where they truly are, as spheres
                                            around the vehicle (frame ``vehicle_ned``)
    /tf            [foxglove.FrameTransform] world -> vehicle_ned (as the flight log's)

Open it together with the flight's MCAP in Foxglove, or give both to ``homing log``
(the declaration error comes from here). ``homing sim --foxglove [HOST:]PORT`` serves the same
channels live (:mod:`companion.logs.live`; ``homing demo --foxglove`` on the port after the
companion's). A truth log is written by the simulator side,
never by the companion: the homing law never reads a position.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from companion.logs import scene
from companion.logs.channels import ChannelSink
from companion.logs.mcap_sink import McapSink

TOPICS = {"/truth/pose": "foxglove.PoseInFrame", "/truth/margin": "homing.Margin",
          "/truth/scene": "foxglove.SceneUpdate", "/tf": "foxglove.FrameTransform"}
PERIODS_S = {"/truth/pose": 0.1, "/truth/margin": 0.1, "/truth/scene": 0.5, "/tf": 1.0}


class TruthLog:
    """Writes the truth samples of one simulated flight to ``target``: an MCAP file, or a
    sink built with :data:`TOPICS` and :data:`PERIODS_S` (the live view's)."""

    def __init__(self, target: Path | ChannelSink, landmark_ids: list[str],
                 landmarks_ned_m: np.ndarray, home_ned_m: np.ndarray, fov_deg: float) -> None:
        self.sink = (McapSink(target, periods_s=PERIODS_S, topics=TOPICS)
                     if isinstance(target, Path) else target)
        self.ids = list(landmark_ids)
        self.landmarks = np.asarray(landmarks_ned_m, dtype=np.float64)
        self.home = np.asarray(home_ned_m, dtype=np.float64)
        self.fov_deg = float(fov_deg)

    def sample(self, stamp_s: float, position_ned_m: Any, velocity_ned_m_s: Any,
               camera_axis_ned: Any) -> None:
        """One truth sample at UNIX ``stamp_s`` (position NED m, velocity NED m/s, unit axis)."""
        self.sink._run(lambda: self._sample(stamp_s, position_ned_m, velocity_ned_m_s,
                                            camera_axis_ned))

    def _sample(self, t: float, pos: Any, vel: Any, axis: Any) -> None:
        s = self.sink
        p = np.asarray(pos, dtype=np.float64)
        rel = self.landmarks - p
        ts = scene.stamp(t)
        if s._due("/truth/pose", t):
            s._taken("/truth/pose", t)
            s._put("/truth/pose", t, {"timestamp": ts, "frame_id": "home_ned", "pose": {
                "position": scene.vec((p - self.home).tolist(), 4),
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}})
        if s._due("/truth/margin", t):
            s._taken("/truth/margin", t)
            u = rel / np.linalg.norm(rel, axis=1, keepdims=True)
            a = np.asarray(axis, dtype=np.float64)
            off = np.degrees(np.arccos(np.clip(u @ a / np.linalg.norm(a), -1.0, 1.0)))
            pair = np.degrees(np.arccos(np.clip(u @ u.T, -1.0, 1.0)))
            v = np.asarray(vel, dtype=np.float64)
            s._put("/truth/margin", t, {
                "timestamp": ts, "fov_margin_deg": round(self.fov_deg - float(pair.max()), 3),
                "cone_margin_deg": round(self.fov_deg / 2 - float(off.max()), 3),
                "distance_m": round(float(np.linalg.norm(p - self.home)), 4),
                "speed_m_s": round(float(math.sqrt(float(v @ v))), 4)})
        if s._due("/truth/scene", t):
            s._taken("/truth/scene", t)
            s._put("/truth/scene", t, {"deletions": [], "entities": [
                scene.spheres("truth", t, self.ids, rel.tolist())]})
        if s._due("/tf", t):
            s._taken("/tf", t)
            tf = scene.frame_transform(t)
            s._put("/tf", t, tf)
        s._maybe_flush(t)

    def close(self) -> None:
        self.sink.close()
