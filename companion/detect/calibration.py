"""Camera calibrations in the formats users already have -> :class:`Calibration`.

Three sources, each naming the image size it was made at:

- **OpenCV** (``format: opencv``): what ``cv::FileStorage`` writes after
  ``calibrateCamera`` or ``fisheye::calibrate`` (OpenCV's ``camera_calibration``
  tutorial program and the ``calibration`` sample both write this), YAML (``%YAML:1.0``,
  ``!!opencv-matrix``), XML or JSON. Keys: ``camera_matrix`` (or ``cameraMatrix``, ``K``),
  ``distortion_coefficients`` (or ``dist_coeffs``, ``distCoeffs``, ``D``),
  ``image_width`` / ``image_height`` (or ``width`` / ``height``), and ``fisheye_model``
  (1 for the fisheye model, as the tutorial program writes it). A plain YAML file with
  the same keys and the matrix as a nested list (or ``{rows, cols, data}``) is read too.
- **ROS** ``camera_info`` YAML (``format: ros``, as ``camera_calibration`` and
  ``camera_calibration_parsers`` write it): ``image_width``, ``image_height``,
  ``camera_matrix: {rows: 3, cols: 3, data: [...]}``, ``distortion_model``
  (``plumb_bob`` and ``rational_polynomial``: pinhole; ``equidistant``: fisheye) and
  ``distortion_coefficients: {data: [...]}``. The raw image is processed, so ``K`` and
  ``D`` are used; ``rectification_matrix`` and ``projection_matrix`` (stereo
  rectification) are not.
- **Inline** in the camera file: ``model``, ``width``, ``height``, ``camera_matrix``
  (3x3 nested list), ``dist_coeffs``.

Every error is a :class:`~companion.errors.ConfigError` naming the file and the key.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import yaml

from companion.core.types import FloatArray
from companion.detect.geometry import Calibration, Model
from companion.errors import ConfigError

Format = Literal["auto", "opencv", "ros"]

_K_KEYS = ("camera_matrix", "cameraMatrix", "K")
_D_KEYS = ("distortion_coefficients", "dist_coeffs", "distCoeffs", "D")
_W_KEYS = ("image_width", "width")
_H_KEYS = ("image_height", "height")
ROS_MODELS: dict[str, Model] = {"plumb_bob": "pinhole", "rational_polynomial": "pinhole",
                                "equidistant": "fisheye"}


def _checked(calib: Calibration) -> Calibration:
    problem = calib.check()
    if problem is not None:
        raise ConfigError(f"{calib.source}: calibration: {problem}")
    return calib


def make_calibration(model: Model, width_px: int, height_px: int, camera_matrix: Any,
                     dist_coeffs: Any, source: str) -> Calibration:
    """A validated :class:`Calibration` from plain values (ConfigError names ``source``)."""
    try:
        k = np.asarray(camera_matrix, dtype=np.float64).reshape(3, 3)
        d = np.asarray(dist_coeffs if dist_coeffs is not None else [], dtype=np.float64).ravel()
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{source}: calibration: camera_matrix must be 9 numbers and the "
                          f"distortion a list of numbers ({exc})") from None
    if model == "pinhole" and d.shape[0] in (1, 2, 3):
        raise ConfigError(f"{source}: calibration: the pinhole model takes 4, 5, 8, 12 or 14 "
                          f"coefficients, got {d.shape[0]}")
    return _checked(Calibration(model=model, width_px=int(width_px), height_px=int(height_px),
                                camera_matrix=k, dist_coeffs=d, source=source))


def _matrix(value: Any, source: str, key: str) -> FloatArray:
    """A matrix written as a nested list, a flat list, or {rows, cols, data}."""
    if isinstance(value, dict):
        if "data" not in value:
            raise ConfigError(f"{source}: {key}: a matrix mapping needs 'data'")
        value = value["data"]
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (ValueError, TypeError):
        raise ConfigError(f"{source}: {key}: expected numbers") from None
    return arr


def _first(raw: dict[str, Any], keys: tuple[str, ...]) -> tuple[str, Any] | None:
    for key in keys:
        if key in raw:
            return key, raw[key]
    return None


def _size(raw: dict[str, Any], source: str) -> tuple[int, int]:
    w = _first(raw, _W_KEYS)
    h = _first(raw, _H_KEYS)
    if w is None or h is None:
        raise ConfigError(f"{source}: image_width, image_height: the calibration must name "
                          "the image size it was made at")
    try:
        wi, hi = int(w[1]), int(h[1])
    except (TypeError, ValueError):
        raise ConfigError(f"{source}: image_width, image_height: expected integers") from None
    return wi, hi


def _from_mapping(raw: dict[str, Any], source: str, model: Model | None) -> Calibration:
    """Plain YAML (OpenCV-style keys) or ROS camera_info."""
    if "distortion_model" in raw:
        name = str(raw["distortion_model"])
        if name not in ROS_MODELS:
            raise ConfigError(f"{source}: distortion_model: {name!r} is not supported "
                              f"(use {', '.join(ROS_MODELS)})")
        model = ROS_MODELS[name]
    k = _first(raw, _K_KEYS)
    if k is None:
        raise ConfigError(f"{source}: camera_matrix: missing")
    d = _first(raw, _D_KEYS)
    w, h = _size(raw, source)
    fisheye = raw.get("fisheye_model")
    if model is None:
        model = "fisheye" if fisheye in (1, True, "1", "true") else "pinhole"
    dist = _matrix(d[1], source, d[0]) if d is not None else np.zeros(0)
    return make_calibration(model, w, h, _matrix(k[1], source, k[0]), dist, source)


def _from_filestorage(path: Path, model: Model | None) -> Calibration:
    source = str(path)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        if not fs.isOpened():
            raise ConfigError(f"{source}: not a file OpenCV's FileStorage can read")

        def node(keys: tuple[str, ...]) -> tuple[str, Any] | None:
            for key in keys:
                n = fs.getNode(key)
                if not n.empty():
                    return key, n
            return None

        k = node(_K_KEYS)
        if k is None:
            raise ConfigError(f"{source}: camera_matrix: missing")
        d = node(_D_KEYS)
        w, h = node(_W_KEYS), node(_H_KEYS)
        if w is None or h is None:
            raise ConfigError(f"{source}: image_width, image_height: the calibration must name "
                              "the image size it was made at")
        km = k[1].mat()
        if km is None:
            raise ConfigError(f"{source}: {k[0]}: not a matrix")
        dm = d[1].mat() if d is not None else np.zeros(0)
        if dm is None:
            raise ConfigError(f"{source}: {d[0] if d else 'distortion_coefficients'}: not a matrix")
        fish = fs.getNode("fisheye_model")
        if model is None:
            model = "fisheye" if not fish.empty() and int(fish.real()) == 1 else "pinhole"
        width, height = w[1].real(), h[1].real()
        if not (math.isfinite(width) and math.isfinite(height)):
            raise ConfigError(f"{source}: image_width, image_height: expected integers")
        return make_calibration(model, int(width), int(height), km, dm, source)
    finally:
        fs.release()


def load_calibration(path: str | Path, fmt: Format = "auto",
                     model: Model | None = None) -> Calibration:
    """Load a calibration file (see the module docstring).

    Parameters
    ----------
    path
        The file.
    fmt
        ``opencv``, ``ros``, or ``auto`` (FileStorage for ``%YAML:1.0``, ``.xml`` and
        FileStorage JSON; otherwise plain YAML, ROS if it has ``distortion_model``).
    model
        Force ``pinhole`` or ``fisheye`` (a FileStorage file from ``fisheye::calibrate``
        written without ``fisheye_model``); None: from the file.

    Raises
    ------
    ConfigError
        Unreadable, unknown format, a missing or malformed key, or an unusable calibration.
    """
    p = Path(path)
    try:
        head = p.read_bytes()[:256]
    except OSError as exc:
        raise ConfigError(f"{p}: calibration: cannot read: {exc.strerror or exc}") from None
    filestorage = head.lstrip().startswith((b"%YAML", b"<?xml", b"<opencv_storage")) or (
        p.suffix.lower() in (".xml", ".json"))
    if fmt == "ros" and filestorage:
        raise ConfigError(f"{p}: calibration.format: ros, but this is an OpenCV FileStorage file")
    if filestorage:
        return _from_filestorage(p, model)
    try:
        raw = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: calibration: not valid YAML: {exc}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{p}: calibration: the top level must be a mapping")
    if fmt == "ros" and "distortion_model" not in raw:
        raise ConfigError(f"{p}: distortion_model: missing (format: ros is a camera_info file)")
    return _from_mapping(raw, str(p), model)


def write_opencv_calibration(path: str | Path, calib: Calibration) -> None:
    """Write ``calib`` as OpenCV's calibration programs do (``cv::FileStorage`` YAML)."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    try:
        fs.write("image_width", calib.width_px)
        fs.write("image_height", calib.height_px)
        fs.write("fisheye_model", 1 if calib.model == "fisheye" else 0)
        fs.write("camera_matrix", np.asarray(calib.camera_matrix, dtype=np.float64))
        fs.write("distortion_coefficients",
                 np.asarray(calib.dist_coeffs, dtype=np.float64).reshape(-1, 1))
    finally:
        fs.release()
