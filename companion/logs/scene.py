"""Foxglove messages for the 3-D panel: the camera cone and the bearing rays.

Everything is drawn in the frame ``vehicle_ned``: origin at the vehicle, axes north, east,
down (the bearings' frame; the companion knows no position). :func:`frame_transform` puts
that frame under ``world`` (x east, y north, z up, as Foxglove's 3-D panel expects), so the
view is upright. Rays are unit bearings drawn :data:`RAY_M` long (bearings carry no range);
the cone is a ``CylinderPrimitive`` with a zero-size bottom, apex at the vehicle, opening
the camera's full FOV about the camera axis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

FRAME = "vehicle_ned"
ROOT = "world"
RAY_M = 5.0
"""Length of a drawn bearing ray and of the drawn cone, m."""

NED_IN_ENU = {"x": math.sqrt(0.5), "y": math.sqrt(0.5), "z": 0.0, "w": 0.0}
"""The rotation taking NED axes to ENU ones (pi about (1, 1, 0) / sqrt 2)."""

COLORS = {"tracked": (0.1, 0.6, 1.0, 1.0), "measured": (1.0, 0.6, 0.1, 0.8),
          "home": (0.2, 0.8, 0.2, 0.8), "cone": (1.0, 1.0, 1.0, 0.15),
          "truth": (1.0, 0.2, 0.8, 0.9)}


def stamp(t_s: float) -> dict[str, int]:
    """UNIX seconds as a Foxglove ``{sec, nsec}``."""
    ns = round(t_s * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def vec(v: Sequence[float] | None, digits: int = 5) -> dict[str, float] | None:
    """A 2- or 3-vector as ``{x, y, z}`` (z 0 for a planar one), rounded."""
    if v is None:
        return None
    z = float(v[2]) if len(v) > 2 else 0.0
    return {"x": round(float(v[0]), digits), "y": round(float(v[1]), digits), "z": round(z, digits)}


def _color(name: str) -> dict[str, float]:
    r, g, b, a = COLORS[name]
    return {"r": r, "g": g, "b": b, "a": a}


def _quat_z_to(axis: Sequence[float]) -> dict[str, float]:
    """The rotation taking +z to the unit vector ``axis`` (x, y, z, w)."""
    x, y, z = (float(axis[0]), float(axis[1]), float(axis[2]) if len(axis) > 2 else 0.0)
    w = 1.0 + z
    if w < 1e-9:
        return {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0}
    qx, qy = -y, x
    n = math.sqrt(w * w + qx * qx + qy * qy)
    return {"x": round(qx / n, 4), "y": round(qy / n, 4), "z": 0.0, "w": round(w / n, 4)}


IDENTITY = {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def rays(name: str, t_s: float, ids: Sequence[str], bearings: Sequence[Sequence[float]],
         length_m: float = RAY_M, labels: bool = True) -> dict[str, Any]:
    """One SceneEntity: a ray per bearing from the vehicle, with the landmark's id at its tip."""
    points = []
    texts = []
    for lid, b in zip(ids, bearings, strict=True):
        tip = vec([float(x) * length_m for x in b], 2)
        assert tip is not None
        points += [{"x": 0.0, "y": 0.0, "z": 0.0}, tip]
        if labels:
            texts.append({"pose": {"position": tip, "orientation": IDENTITY["orientation"]},
                          "billboard": True, "font_size": 14.0, "scale_invariant": True,
                          "color": _color(name), "text": str(lid)})
    return {"timestamp": stamp(t_s), "frame_id": FRAME, "id": name,
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": True,
            "lines": [{"type": 2, "pose": IDENTITY, "thickness": 2.0, "scale_invariant": True,
                       "points": points, "color": _color(name)}] if points else [],
            "texts": texts}


def cone(t_s: float, axis: Sequence[float], fov_deg: float,
         length_m: float = RAY_M) -> dict[str, Any]:
    """One SceneEntity: the camera cone (full FOV ``fov_deg``) about the unit ``axis``."""
    a = [float(x) for x in axis] + ([0.0] if len(axis) == 2 else [])
    centre = vec([x * length_m / 2 for x in a], 3)
    assert centre is not None
    width = 2.0 * length_m * math.tan(math.radians(min(fov_deg, 170.0)) / 2)
    return {"timestamp": stamp(t_s), "frame_id": FRAME, "id": "cone",
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": True,
            "cylinders": [{"pose": {"position": centre, "orientation": _quat_z_to(a)},
                           "size": {"x": round(width, 3), "y": round(width, 3), "z": length_m},
                           "bottom_scale": 0.0, "top_scale": 1.0, "color": _color("cone")}]}


def spheres(name: str, t_s: float, ids: Sequence[str], points_ned: Sequence[Sequence[float]],
            diameter_m: float = 0.5) -> dict[str, Any]:
    """One SceneEntity: a sphere per point (NED, m, relative to the vehicle), labelled."""
    sph, texts = [], []
    for lid, p in zip(ids, points_ned, strict=True):
        pos = vec(p, 3)
        assert pos is not None
        sph.append({"pose": {"position": pos, "orientation": IDENTITY["orientation"]},
                    "size": {"x": diameter_m, "y": diameter_m, "z": diameter_m},
                    "color": _color(name)})
        texts.append({"pose": {"position": pos, "orientation": IDENTITY["orientation"]},
                      "billboard": True, "font_size": 14.0, "scale_invariant": True,
                      "color": _color(name), "text": str(lid)})
    return {"timestamp": stamp(t_s), "frame_id": FRAME, "id": name,
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": True,
            "spheres": sph, "texts": texts}


def frame_transform(t_s: float) -> dict[str, Any]:
    """``world`` (ENU) -> ``vehicle_ned``: a rotation only (the vehicle drawn at the origin)."""
    return {"timestamp": stamp(t_s), "parent_frame_id": ROOT, "child_frame_id": FRAME,
            "translation": {"x": 0.0, "y": 0.0, "z": 0.0}, "rotation": NED_IN_ENU}
