"""The simulator's truth: geodetic samples -> NED metres about the takeoff point.

ArduCopter SITL: SIM_STATE (id 108), asked for with MAV_CMD_SET_MESSAGE_INTERVAL on the GCS
link (``GCS_Common.cpp`` ``MSG_SIM_STATE`` -> ``SITL.cpp`` ``SIM::sim_state_send``: the
simulator's own state, lat_int/lon_int in degE7, alt AMSL in m, vn/ve/vd in m/s; it is in no
stream by default). ``SIM_Aircraft.cpp`` ``update_position`` turns the simulated metres into a
location with ``Location::offset`` (a flat earth scaled by ``LATLON_TO_M``), so the truth is
converted back with the inverse, ``Location::get_distance_NED``; it is quantised to 1e-7 deg
(1.1 cm) and 1 cm of height.

PX4 SIH: HIL_STATE_QUATERNION on the SIH display link (``px4-rc.mavlink`` streams it at 25 Hz,
``HIL_STATE_QUATERNION.hpp`` fills it from the ``*_groundtruth`` topics that ``sih.cpp``
publishes); SIH integrates in WGS-84 ECEF, so the truth goes geodetic -> ECEF -> NED.

The origin is the true position on the ground just after arming (the takeoff point): the
landmarks' NED metres are relative to it, z = 0 is the ground there. The links that fill a
:class:`TruthStore` are in :mod:`bench.sitl.link`.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.sitl.errors import SetupError

LATLON_TO_M = 0.011131884502145034
"""ArduPilot ``AP_Math/definitions.h``: metres per 1e-7 degree of latitude (flat earth)."""
WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3


class Projection:
    """Geodetic truth (degE7, degE7, m) -> NED metres about an origin, for one simulator.

    ``ardupilot``: the inverse of ``SIM_Aircraft::update_position`` (``Location::offset``),
    i.e. ``Location::get_distance_NED``: north = dlat * LATLON_TO_M, east = dlon *
    LATLON_TO_M * cos(mean latitude). ``px4``: WGS-84 geodetic -> ECEF -> NED, the frame
    SIH integrates in (``sih.cpp`` ``_p_E``, ``LatLonAlt::toEcef``).
    """

    def __init__(self, kind: str, lat_e7: float, lon_e7: float, alt_m: float) -> None:
        self.kind = kind
        self.lat_e7, self.lon_e7, self.alt_m = float(lat_e7), float(lon_e7), float(alt_m)
        lat, lon = math.radians(self.lat_e7 * 1e-7), math.radians(self.lon_e7 * 1e-7)
        self._ecef0 = _ecef(np.array([lat]), np.array([lon]), np.array([self.alt_m]))[0]
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        self._r_ned_ecef = np.array([[-sl * co, -sl * so, cl], [-so, co, 0.0],
                                     [-cl * co, -cl * so, -sl]])

    def to_ned(self, lat_e7: np.ndarray, lon_e7: np.ndarray, alt_m: np.ndarray) -> np.ndarray:
        """Rows of NED metres for arrays of degE7 latitude, longitude and AMSL metres."""
        lat_e7 = np.asarray(lat_e7, dtype=np.float64)
        lon_e7 = np.asarray(lon_e7, dtype=np.float64)
        alt_m = np.asarray(alt_m, dtype=np.float64)
        if self.kind == "ardupilot":
            dlon = (lon_e7 - self.lon_e7 + 1.8e9) % 3.6e9 - 1.8e9
            scale = np.maximum(np.cos(np.radians((lat_e7 + self.lat_e7) * 0.5e-7)), 0.01)
            return np.column_stack([(lat_e7 - self.lat_e7) * LATLON_TO_M,
                                    dlon * LATLON_TO_M * scale, self.alt_m - alt_m])
        ecef = _ecef(np.radians(lat_e7 * 1e-7), np.radians(lon_e7 * 1e-7), alt_m)
        out: np.ndarray = (ecef - self._ecef0) @ self._r_ned_ecef.T
        return out

    def describe(self) -> dict[str, Any]:
        """The origin in degrees and AMSL metres (for the log and the samples file)."""
        return {"kind": self.kind, "lat_deg": self.lat_e7 * 1e-7, "lon_deg": self.lon_e7 * 1e-7,
                "alt_amsl_m": round(self.alt_m, 3)}


def _ecef(lat: np.ndarray, lon: np.ndarray, h: np.ndarray) -> np.ndarray:
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    return np.column_stack([(n + h) * np.cos(lat) * np.cos(lon), (n + h) * np.cos(lat) * np.sin(lon),
                            (n * (1.0 - WGS84_E2) + h) * np.sin(lat)])


@dataclass
class TruthNow:
    """One truth sample in NED: receive time (UNIX s), position (m) and velocity (m/s), and the
    true attitude [w, x, y, z] (body FRD -> NED) when the simulator sent one."""

    t_s: float
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    q_ned_body: np.ndarray | None = None


class TruthStore:
    """Every truth sample (receive time, degE7, degE7, m AMSL, NED m/s), thread-safe."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._lock = threading.Lock()
        self._t: list[float] = []
        self._geo: list[tuple[int, int, float]] = []
        self._vel: list[tuple[float, float, float]] = []
        self._q_latest: tuple[float, ...] | None = None
        self.projection: Projection | None = None

    def add(self, t_s: float, lat_e7: int, lon_e7: int, alt_m: float,
            vel: tuple[float, float, float], q: tuple[float, ...] | None = None) -> None:
        """One sample as the simulator sent it, received at ``t_s`` (UNIX s); ``q`` the true
        attitude [w, x, y, z] (only the newest is kept)."""
        with self._lock:
            self._t.append(t_s)
            self._geo.append((lat_e7, lon_e7, alt_m))
            self._vel.append(vel)
            self._q_latest = q

    @property
    def count(self) -> int:
        with self._lock:
            return len(self._t)

    def latest_geo(self) -> tuple[float, tuple[int, int, float], tuple[float, float, float]] | None:
        """The newest sample as received, or None before the first."""
        with self._lock:
            if not self._t:
                return None
            return self._t[-1], self._geo[-1], self._vel[-1]

    def set_origin_here(self, samples: int = 10) -> Projection:
        """The origin: the mean of the last ``samples`` positions (the vehicle is on the ground)."""
        with self._lock:
            geo = np.asarray(self._geo[-samples:], dtype=np.float64)
        if len(geo) == 0:
            raise SetupError("no truth sample to take the origin from")
        self.projection = Projection(self.kind, *geo.mean(axis=0))
        return self.projection

    def latest(self) -> TruthNow | None:
        """The newest sample in NED (None before the origin is set or the first sample)."""
        got = self.latest_geo()
        if got is None or self.projection is None:
            return None
        t, (lat, lon, alt), vel = got
        with self._lock:
            q = self._q_latest
        pos = self.projection.to_ned(np.array([lat]), np.array([lon]), np.array([alt]))[0]
        return TruthNow(t, pos, np.asarray(vel, dtype=np.float64),
                        np.asarray(q, dtype=np.float64) if q is not None else None)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, positions NED, velocities NED) of every sample so far."""
        with self._lock:
            t = np.asarray(self._t, dtype=np.float64)
            geo = np.asarray(self._geo, dtype=np.float64).reshape(-1, 3)
            vel = np.asarray(self._vel, dtype=np.float64).reshape(-1, 3)
        if self.projection is None:
            raise SetupError("the truth origin was never set")
        return t, self.projection.to_ned(geo[:, 0], geo[:, 1], geo[:, 2]), vel


def interp_rows(t_query: np.ndarray, t: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``rows`` (sampled at ``t``) at ``t_query``."""
    return np.column_stack([np.interp(t_query, t, rows[:, k]) for k in range(rows.shape[1])])
