"""Pure image renderer: fiducial markers seen by a pinhole (optionally distorted) camera.

What it draws (grey, uint8):

- the ground (NED z = 0) with a seeded low-contrast texture, the sky above the horizon
  (``background: texture``), or a flat grey (``flat``);
- posts: a dark pole from the ground to each raised marker (landmark z < 0);
- markers: textured squares (OpenCV's ArUco / AprilTag bitmaps with one white cell of
  quiet zone around the black square) of edge ``size_m`` (the black square) centred on
  the landmark, facing up (on the ground or on a post top) or toward a point;
- occlusion: markers are drawn far to near (a near marker covers a far one);
- motion blur: the camera moves over the exposure (position along the velocity, attitude
  along the angular velocity); the markers are the average of N poses spread over the
  exposure (N from the image motion, one sample per ``blur_step_px``), composited over
  the background of the mid-exposure pose (the background is not blurred);
- noise: additive Gaussian grey-level noise of ``noise_grey`` (1 sigma), drawn from the
  injected Generator through a 256-entry inverse-CDF table (tails cut at 2.9 sigma).

Camera model. OpenCV's pinhole: normalised x = X/Z, y = Y/Z in the optical frame
(x right, y down, z forward), distorted by k1 k2 p1 p2 k3
(:func:`distort_normalized`, the formula of OpenCV's ``calib3d`` documentation, written
out here so the detector's OpenCV undistortion is checked against an independent
forward model), then u = fx x + s y + cx, v = fy y + cy, pixel centres at integers. A
distorted image is rendered as an ideal pinhole image with the same focal length on a
canvas that covers the undistorted footprint, then resampled once through a map
computed at construction by inverting :func:`distort_normalized` (Newton's method).
With ``supersample`` s, all of this is done at s times the resolution and each s x s
block averaged into one pixel, so the resampling does not alias where the lens shrinks
the image.

Markers are drawn by ``warpPerspective`` of a texture whose pixel density matches the
projected size (a power-of-two mip level), into the marker's bounding box only.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

from companion.core.types import FloatArray

WHITE = 230.0
BLACK = 25.0
SKY = 200.0
FLAT = 120.0
POST = 60.0
POST_WIDTH_M = 0.12
QUIET_CELLS = 1
MIP_LEVELS = (1, 2, 4, 8, 16, 32)
GROUND_HALF_M = 60.0
GROUND_TEXTURE_PX = 1024
MIN_DEPTH_M = 0.05


@dataclass(frozen=True, slots=True)
class PinholeCamera:
    """Intrinsics of the rendered camera: size, K (3x3), k1 k2 p1 p2 k3."""

    width_px: int
    height_px: int
    camera_matrix: FloatArray
    dist_coeffs: FloatArray = field(default_factory=lambda: np.zeros(5))

    @staticmethod
    def from_fov(width_px: int, height_px: int, fov_deg: float,
                 dist_coeffs: Sequence[float] = (0.0, 0.0, 0.0, 0.0, 0.0),
                 focal_px: float | None = None) -> PinholeCamera:
        """A centred camera whose inscribed cone (the image's short side) spans ``fov_deg``.

        The mission's FOV cone (full apex angle) then fits inside the image: a landmark
        inside the cone is inside the picture.
        """
        f = focal_px if focal_px is not None else 0.5 * min(width_px, height_px) / math.tan(
            math.radians(fov_deg) / 2.0)
        k = np.array([[f, 0.0, (width_px - 1) / 2.0], [0.0, f, (height_px - 1) / 2.0],
                      [0.0, 0.0, 1.0]])
        d = np.zeros(5)
        d[: len(dist_coeffs)] = dist_coeffs
        return PinholeCamera(width_px, height_px, k, d)

    @property
    def distorted(self) -> bool:
        return bool(np.any(self.dist_coeffs != 0.0))


def distort_normalized(xy: FloatArray, dist: FloatArray) -> FloatArray:
    """OpenCV's pinhole distortion (k1 k2 p1 p2 k3) of normalised points (n, 2)."""
    k1, k2, p1, p2, k3 = (float(c) for c in np.asarray(dist, dtype=np.float64)[:5])
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return np.column_stack([xd, yd])


def undistort_newton(xy_d: FloatArray, dist: FloatArray, iterations: int = 30) -> FloatArray:
    """Invert :func:`distort_normalized` by Newton's method (numerical Jacobian), (n, 2)."""
    target = np.asarray(xy_d, dtype=np.float64)
    x = target.copy()
    h = 1e-7
    for _ in range(iterations):
        f0 = distort_normalized(x, dist) - target
        jx = (distort_normalized(x + np.array([h, 0.0]), dist) - target - f0) / h
        jy = (distort_normalized(x + np.array([0.0, h]), dist) - target - f0) / h
        det = jx[:, 0] * jy[:, 1] - jy[:, 0] * jx[:, 1]
        det = np.where(np.abs(det) < 1e-12, 1e-12, det)
        dx = (jy[:, 1] * f0[:, 0] - jy[:, 0] * f0[:, 1]) / det
        dy = (-jx[:, 1] * f0[:, 0] + jx[:, 0] * f0[:, 1]) / det
        x = x - np.column_stack([dx, dy])
        if float(np.abs(f0).max(initial=0.0)) < 1e-13:
            break
    return x


def project_points(points_ned: FloatArray, position_m: FloatArray, r_ned_cam: FloatArray,
                   camera: PinholeCamera) -> tuple[FloatArray, FloatArray]:
    """Pixels (n, 2) of NED points, and their depth along the optical axis (n,).

    Points at or behind the camera have depth <= 0; their pixels are meaningless.
    """
    cam = (np.asarray(points_ned, dtype=np.float64) - position_m) @ r_ned_cam
    z = cam[:, 2]
    safe = np.where(np.abs(z) < 1e-9, 1e-9, z)
    xy = cam[:, :2] / safe[:, None]
    xy = distort_normalized(xy, camera.dist_coeffs) if camera.distorted else xy
    k = camera.camera_matrix
    u = k[0, 0] * xy[:, 0] + k[0, 1] * xy[:, 1] + k[0, 2]
    v = k[1, 1] * xy[:, 1] + k[1, 2]
    return np.column_stack([u, v]), z


@dataclass(frozen=True, slots=True)
class MarkerPlate:
    """One marker in the world.

    Attributes
    ----------
    marker_id : int
        Dictionary id.
    centre_ned : FloatArray
        Centre of the black square, NED m (the landmark position).
    u_ned, v_ned : FloatArray
        Unit directions of the printed image's right and down, NED. The printed face
        looks along -(u x v).
    size_m : float
        Edge of the black square, m.
    """

    marker_id: int
    centre_ned: FloatArray
    u_ned: FloatArray
    v_ned: FloatArray
    size_m: float

    @staticmethod
    def facing_up(marker_id: int, centre_ned: FloatArray, size_m: float,
                  yaw_rad: float = 0.0) -> MarkerPlate:
        """Flat, printed face up; its top toward ``yaw_rad`` (0: north)."""
        top = np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
        right = np.array([-math.sin(yaw_rad), math.cos(yaw_rad), 0.0])
        return MarkerPlate(marker_id, np.asarray(centre_ned, float), right, -top, size_m)

    @staticmethod
    def facing(marker_id: int, centre_ned: FloatArray, size_m: float,
               toward_ned: FloatArray) -> MarkerPlate:
        """Vertical, printed face toward the horizontal direction of ``toward_ned``."""
        c = np.asarray(centre_ned, dtype=np.float64)
        d = np.asarray(toward_ned, dtype=np.float64) - c
        d[2] = 0.0
        n = float(np.linalg.norm(d))
        out = d / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])
        down = np.array([0.0, 0.0, 1.0])
        right = np.cross(down, -out)
        return MarkerPlate(marker_id, c, right / np.linalg.norm(right), down, size_m)

    @property
    def normal_ned(self) -> FloatArray:
        """The printed face's outward normal."""
        n: FloatArray = -np.cross(self.u_ned, self.v_ned)
        return n

    def corners_ned(self) -> FloatArray:
        """The black square's corners in the ArUco order (TL, TR, BR, BL), (4, 3)."""
        h = 0.5 * self.size_m
        u, v, c = self.u_ned, self.v_ned, self.centre_ned
        return np.array([c - h * u - h * v, c + h * u - h * v, c + h * u + h * v,
                         c - h * u + h * v])


@dataclass(frozen=True, slots=True)
class CameraPose:
    """The camera at mid-exposure: position, attitude (optical -> NED) and their rates."""

    position_m: FloatArray
    r_ned_cam: FloatArray
    velocity_m_s: FloatArray = field(default_factory=lambda: np.zeros(3))
    omega_ned_rad_s: FloatArray = field(default_factory=lambda: np.zeros(3))

    def at(self, dt_s: float) -> CameraPose:
        """The pose ``dt_s`` later, moving at constant velocity and angular velocity."""
        rot, _ = cv2.Rodrigues(np.asarray(self.omega_ned_rad_s, dtype=np.float64) * dt_s)
        return CameraPose(self.position_m + self.velocity_m_s * dt_s, rot @ self.r_ned_cam,
                          self.velocity_m_s, self.omega_ned_rad_s)


def _gaussian_lut(sigma: float) -> np.ndarray:
    nd = statistics.NormalDist()
    return np.array([[sigma * nd.inv_cdf((i + 0.5) / 256.0) for i in range(256)]],
                    dtype=np.float32)


class MarkerRenderer:
    """Renders :class:`MarkerPlate` s for one camera (see the module docstring).

    Parameters
    ----------
    camera
        Intrinsics (and distortion) of the image produced.
    plates
        The markers.
    dictionary_name
        The marker family (:data:`companion.detect.markers.DICTIONARIES`).
    rng
        The Generator for noise and the ground texture.
    noise_grey
        1-sigma additive noise, grey levels.
    background
        ``texture`` (ground texture and sky) or ``flat``.
    blur_step_px
        One exposure sample per this many pixels of image motion.
    max_blur_samples
        Cap on the samples per frame.
    supersample
        Render at this many times the resolution and average each s x s block into one
        pixel (``INTER_AREA``), as a sensor pixel integrates its area. For distorted
        lenses: a barrel lens shrinks the image toward its edges, and a single bilinear
        resampling of the ideal canvas then aliases the edges there (1 = off).
    """

    def __init__(self, camera: PinholeCamera, plates: Sequence[MarkerPlate],
                 dictionary_name: str, rng: np.random.Generator, *, noise_grey: float = 2.0,
                 background: Literal["texture", "flat"] = "texture", blur_step_px: float = 0.5,
                 max_blur_samples: int = 16, supersample: int = 1) -> None:
        from companion.detect.markers import dictionary, marker_cells  # noqa: PLC0415

        if supersample < 1:
            raise ValueError("supersample must be a whole number >= 1")
        self.supersample = int(supersample)
        self.camera = camera
        self.plates = tuple(plates)
        self.background = background
        self.blur_step_px = blur_step_px
        self.max_blur_samples = max_blur_samples
        self._rng = rng
        self._lut = _gaussian_lut(noise_grey) if noise_grey > 0 else None
        d = dictionary(dictionary_name)
        self._cells = marker_cells(dictionary_name)
        self._plate_cells = self._cells + 2 * QUIET_CELLS
        self._textures: dict[tuple[int, int], np.ndarray] = {}
        for plate in self.plates:
            for level in MIP_LEVELS:
                img = np.asarray(cv2.aruco.generateImageMarker(d, plate.marker_id, self._cells * level,
                                                                 borderBits=1))
                face = np.where(img > 127, WHITE, BLACK).astype(np.float32)
                pad = QUIET_CELLS * level
                tex = np.asarray(cv2.copyMakeBorder(face, pad, pad, pad, pad,
                                                    cv2.BORDER_CONSTANT, value=WHITE))
                self._textures[(plate.marker_id, level)] = np.asarray(cv2.merge(
                    [tex, np.ones_like(tex)]))
        self._setup_canvas()
        if background == "texture":
            low = rng.random((24, 24)).astype(np.float32)
            mid = rng.random((160, 160)).astype(np.float32)
            g = (0.7 * cv2.resize(low, (GROUND_TEXTURE_PX,) * 2, interpolation=cv2.INTER_CUBIC)
                 + 0.3 * cv2.resize(mid, (GROUND_TEXTURE_PX,) * 2,
                                    interpolation=cv2.INTER_LINEAR))
            self._ground = (95.0 + 70.0 * np.clip(g, 0.0, 1.0)).astype(np.float32)

    def _setup_canvas(self) -> None:
        cam = self.camera
        s = self.supersample
        if s > 1:  # sub-pixel (i, j) of pixel (u, v) is at s u + i: centres s u + (s - 1) / 2
            k0 = cam.camera_matrix
            k_hi = np.array([[s * k0[0, 0], s * k0[0, 1], s * k0[0, 2] + 0.5 * (s - 1)],
                             [0.0, s * k0[1, 1], s * k0[1, 2] + 0.5 * (s - 1)], [0.0, 0.0, 1.0]])
            cam = PinholeCamera(s * cam.width_px, s * cam.height_px, k_hi, cam.dist_coeffs)
        k = cam.camera_matrix
        self._k_inv = np.linalg.inv(k)
        if not cam.distorted:
            self._canvas_size = (cam.width_px, cam.height_px)
            self._k_canvas = k.copy()
            self._maps = None
        else:
            us, vs = np.meshgrid(np.arange(cam.width_px, dtype=np.float64),
                                 np.arange(cam.height_px, dtype=np.float64))
            yd = (vs.ravel() - k[1, 2]) / k[1, 1]
            xd = (us.ravel() - k[0, 2] - k[0, 1] * yd) / k[0, 0]
            ideal = undistort_newton(np.column_stack([xd, yd]), cam.dist_coeffs)
            f = k[0, 0]
            px = f * ideal[:, 0] + k[0, 1] * ideal[:, 1]
            py = k[1, 1] * ideal[:, 1]
            x0, y0 = math.floor(px.min()) - 2, math.floor(py.min()) - 2
            w = math.ceil(px.max()) - x0 + 3
            h = math.ceil(py.max()) - y0 + 3
            if w > 4 * cam.width_px or h > 4 * cam.height_px:
                raise ValueError("distortion too strong to render (canvas over 4x the image)")
            self._canvas_size = (int(w), int(h))
            self._k_canvas = np.array([[f, k[0, 1], -x0], [0.0, k[1, 1], -y0], [0.0, 0.0, 1.0]])
            mx = (px - x0).reshape(cam.height_px, cam.width_px).astype(np.float32)
            my = (py - y0).reshape(cam.height_px, cam.width_px).astype(np.float32)
            self._maps = cv2.convertMaps(mx, my, cv2.CV_16SC2)
        w, h = self._canvas_size
        gu, gv = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        self._grid_u, self._grid_v = gu, gv

    # -- the scene ------------------------------------------------------------------------

    def _homography(self, origin: FloatArray, du: FloatArray, dv: FloatArray,
                    pose: CameraPose) -> FloatArray:
        """Texture pixel (tx, ty) at NED origin + tx du + ty dv -> canvas pixel."""
        rt = pose.r_ned_cam.T
        m = np.column_stack([rt @ du, rt @ dv, rt @ (origin - pose.position_m)])
        h: FloatArray = self._k_canvas @ m
        return h

    def _draw_background(self, pose: CameraPose) -> np.ndarray:
        w, h = self._canvas_size
        if self.background == "flat" or pose.position_m[2] > -0.01:  # no ground seen from it
            return np.full((h, w), FLAT, dtype=np.float32)
        t = GROUND_TEXTURE_PX
        step = 2.0 * GROUND_HALF_M / t
        centre = np.array([round(pose.position_m[0]), round(pose.position_m[1]), 0.0])
        origin = centre + np.array([GROUND_HALF_M - 0.5 * step, -GROUND_HALF_M + 0.5 * step, 0.0])
        hmat = self._homography(origin, np.array([0.0, step, 0.0]), np.array([-step, 0.0, 0.0]),
                                pose)
        canvas = cv2.warpPerspective(self._ground, hmat, (w, h), flags=cv2.INTER_LINEAR,
                                     borderMode=cv2.BORDER_REFLECT)
        # Rays that do not go down (NED z <= 0) do not reach the ground: sky.
        row = (pose.r_ned_cam @ np.linalg.inv(self._k_canvas))[2]
        corners = [row[0] * x + row[1] * y + row[2] for x in (0, w) for y in (0, h)]
        if min(corners) <= 0.0:
            down = row[0] * self._grid_u + row[1] * self._grid_v + row[2]
            canvas[down <= 0.02] = SKY
        return canvas

    def _draw_posts(self, canvas: np.ndarray, pose: CameraPose) -> None:
        for plate in self.plates:
            if plate.centre_ned[2] >= -0.05:
                continue
            base = np.array([plate.centre_ned[0], plate.centre_ned[1], 0.0])
            ends = np.vstack([base, plate.centre_ned])
            cam = (ends - pose.position_m) @ pose.r_ned_cam
            if np.any(cam[:, 2] <= MIN_DEPTH_M):
                continue
            pix = (self._k_canvas @ (cam / cam[:, 2:3]).T).T[:, :2]
            width = max(1, round(self._k_canvas[0, 0] * POST_WIDTH_M / float(cam[:, 2].mean())))
            p0 = (round(pix[0, 0]), round(pix[0, 1]))
            p1 = (round(pix[1, 0]), round(pix[1, 1]))
            if max(abs(v) for v in (*p0, *p1)) < 1e6:
                cv2.line(canvas, p0, p1, POST, int(width), cv2.LINE_AA)

    def _plate_frame(self, plate: MarkerPlate) -> tuple[FloatArray, float]:
        cell_m = plate.size_m / self._cells
        return plate.centre_ned - 0.5 * self._plate_cells * cell_m * (plate.u_ned + plate.v_ned), \
            self._plate_cells * cell_m

    def _plate_quad(self, plate: MarkerPlate, pose: CameraPose) -> FloatArray | None:
        """The plate's canvas quad (4, 2), or None if any corner is not in front."""
        origin, side = self._plate_frame(plate)
        corners = np.array([origin, origin + side * plate.u_ned,
                            origin + side * (plate.u_ned + plate.v_ned),
                            origin + side * plate.v_ned])
        cam = (corners - pose.position_m) @ pose.r_ned_cam
        if np.any(cam[:, 2] <= MIN_DEPTH_M):
            return None
        # Facing away: the camera sees the back of the plate.
        if float(plate.normal_ned @ (pose.position_m - plate.centre_ned)) <= 0.0:
            return None
        quad: FloatArray = (self._k_canvas @ (cam / cam[:, 2:3]).T).T[:, :2]
        return quad

    def _draw_plate(self, acc: dict[int, list[np.ndarray | int]], index: int,
                    plate: MarkerPlate, pose: CameraPose, roi: tuple[int, int, int, int]) -> None:
        quad = self._plate_quad(plate, pose)
        if quad is None:
            return
        edge = max(float(np.linalg.norm(quad[i] - quad[(i + 1) % 4])) for i in range(4))
        per_cell = edge / self._plate_cells
        level = max((lv for lv in MIP_LEVELS if lv <= per_cell), default=MIP_LEVELS[0])
        tex = self._textures[(plate.marker_id, level)]
        texels = tex.shape[0]
        origin, side = self._plate_frame(plate)
        step = side / texels
        # Texel centres sit half a texel in from the plate's edge.
        h = self._homography(origin + 0.5 * step * (plate.u_ned + plate.v_ned),
                             step * plate.u_ned, step * plate.v_ned, pose)
        x0, y0, x1, y1 = roi
        shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
        warped = cv2.warpPerspective(tex, shift @ h, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                                     borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0))
        slot = acc.setdefault(index, [np.zeros((y1 - y0, x1 - x0, 2), np.float32), 0])
        slot[0] += warped
        slot[1] += 1

    def _roi(self, quads: list[FloatArray]) -> tuple[int, int, int, int] | None:
        w, h = self._canvas_size
        pts = np.vstack(quads)
        x0 = max(0, math.floor(float(pts[:, 0].min())) - 2)
        y0 = max(0, math.floor(float(pts[:, 1].min())) - 2)
        x1 = min(w, math.ceil(float(pts[:, 0].max())) + 3)
        y1 = min(h, math.ceil(float(pts[:, 1].max())) + 3)
        return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None

    def blur_samples(self, pose: CameraPose, exposure_s: float) -> int:
        """Exposure samples for this pose: one per ``blur_step_px`` of image motion."""
        if exposure_s <= 0.0:
            return 1
        f = float(self._k_canvas[0, 0])
        depths = [float(np.linalg.norm(p.centre_ned - pose.position_m)) for p in self.plates]
        near = max(min(depths, default=1.0), 0.5)
        rate = float(np.linalg.norm(pose.omega_ned_rad_s)) + float(
            np.linalg.norm(pose.velocity_m_s)) / near
        motion_px = rate * exposure_s * f
        return int(min(self.max_blur_samples, max(1, math.ceil(motion_px / self.blur_step_px))))

    def render(self, pose: CameraPose, exposure_s: float = 0.0,
               hidden: frozenset[int] = frozenset()) -> np.ndarray:
        """One frame at mid-exposure ``pose``, uint8 (height, width).

        ``hidden``: indexes of plates not drawn (an occlusion fault).
        """
        canvas = self._draw_background(pose)
        self._draw_posts(canvas, pose)
        n = self.blur_samples(pose, exposure_s)
        poses = [pose.at(((i + 0.5) / n - 0.5) * exposure_s) for i in range(n)] if n > 1 \
            else [pose]
        # Painter's algorithm: far markers first, so a near one covers what it hides.
        order = sorted(range(len(self.plates)), key=lambda i: -float(np.linalg.norm(
            self.plates[i].centre_ned - pose.position_m)))
        for index in order:
            plate = self.plates[index]
            if index in hidden:
                continue
            quads = [q for q in (self._plate_quad(plate, p) for p in poses) if q is not None]
            if not quads:
                continue
            roi = self._roi(quads)
            if roi is None:
                continue
            acc: dict[int, list[np.ndarray | int]] = {}
            for p in poses:
                self._draw_plate(acc, index, plate, p, roi)
            if index not in acc:
                continue
            total, _count = acc[index]
            assert isinstance(total, np.ndarray)
            val = total[:, :, 0] / n
            alpha = total[:, :, 1] / n
            x0, y0, x1, y1 = roi
            region = canvas[y0:y1, x0:x1]
            region *= 1.0 - alpha
            region += val
        if self._maps is not None:
            canvas = cv2.remap(canvas, self._maps[0], self._maps[1], cv2.INTER_LINEAR)
        if self.supersample > 1:
            canvas = cv2.resize(canvas, (self.camera.width_px, self.camera.height_px),
                                interpolation=cv2.INTER_AREA)
        if self._lut is not None:
            idx = self._rng.integers(0, 256, canvas.shape, dtype=np.uint8)
            canvas += cv2.LUT(idx, self._lut)
        canvas += 0.5  # round, not truncate, to uint8
        np.clip(canvas, 0.0, 255.0, out=canvas)
        out: np.ndarray = canvas.astype(np.uint8)
        return out
