"""Calibration loaders: OpenCV FileStorage (a real calibrateCamera run), ROS camera_info, errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.detect.calibration import load_calibration, write_opencv_calibration
from companion.detect.geometry import Calibration
from companion.errors import ConfigError

K_TRUE = np.array([[520.0, 0.0, 318.0], [0.0, 515.0, 242.0], [0.0, 0.0, 1.0]])
D_TRUE = np.array([-0.21, 0.07, 0.001, -0.0015, 0.0])


def synthetic_calibration() -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's standard procedure on synthetic views of a 9x6 chessboard."""
    rng = np.random.default_rng(3)
    board = np.zeros((54, 3), np.float32)
    board[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025
    obj, img = [], []
    for _ in range(12):
        rvec = rng.uniform(-0.4, 0.4, 3)
        tvec = np.array([rng.uniform(-0.12, 0.0), rng.uniform(-0.08, 0.0), rng.uniform(0.3, 0.5)])
        px, _ = cv2.projectPoints(board, rvec, tvec, K_TRUE, D_TRUE)
        obj.append(board)
        img.append((px.reshape(-1, 1, 2) + rng.normal(0, 0.05, (54, 1, 2))).astype(np.float32))
    _, k, d, _, _ = cv2.calibrateCamera(obj, img, (640, 480), None, None)
    return k, d


def test_opencv_filestorage_from_a_real_calibrate_camera_run(tmp_path: Path) -> None:
    k, d = synthetic_calibration()
    path = tmp_path / "calib.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", k)
    fs.write("distortion_coefficients", d)
    fs.release()
    assert path.read_text().startswith("%YAML")  # "%YAML:1.0" (OpenCV 4) or "%YAML 1.2" (5)
    calib = load_calibration(path)
    assert calib.model == "pinhole" and (calib.width_px, calib.height_px) == (640, 480)
    assert np.allclose(calib.camera_matrix, K_TRUE, atol=3.0)
    assert np.allclose(calib.dist_coeffs, d.ravel())


def test_opencv_tutorial_layout_with_fisheye_flag(tmp_path: Path) -> None:
    path = tmp_path / "out_camera_data.yml"
    path.write_text(
        "%YAML:1.0\n---\ncalibration_time: \"x\"\nnr_of_frames: 25\nimage_width: 1280\n"
        "image_height: 720\nboard_width: 9\nboard_height: 6\nsquare_size: 25.\nfisheye_model: 1\n"
        "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
        "   data: [ 600., 0., 640., 0., 600., 360., 0., 0., 1. ]\n"
        "distortion_coefficients: !!opencv-matrix\n   rows: 4\n   cols: 1\n   dt: d\n"
        "   data: [ 0.1, -0.02, 0.003, -0.001 ]\navg_reprojection_error: 0.21\n")
    calib = load_calibration(path)
    assert calib.model == "fisheye"
    assert calib.camera_matrix[0, 0] == 600.0 and calib.dist_coeffs.shape == (4,)


def test_write_then_read_round_trip(tmp_path: Path) -> None:
    c = Calibration("fisheye", 800, 600, K_TRUE, np.array([0.1, 0.0, 0.01, 0.0]), "x")
    write_opencv_calibration(tmp_path / "c.yaml", c)
    back = load_calibration(tmp_path / "c.yaml")
    assert back.model == "fisheye" and np.allclose(back.camera_matrix, K_TRUE)


ROS = """image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [520.0, 0.0, 318.0, 0.0, 515.0, 242.0, 0.0, 0.0, 1.0]
distortion_model: {model}
distortion_coefficients:
  rows: 1
  cols: {n}
  data: {data}
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [510, 0, 318, 0, 0, 510, 242, 0, 0, 0, 1, 0]
"""


@pytest.mark.parametrize(("model", "data", "expected"), [
    ("plumb_bob", [-0.21, 0.07, 0.001, -0.0015, 0.0], "pinhole"),
    ("rational_polynomial", [-0.2, 0.07, 0.001, -0.001, 0.0, 0.01, 0.0, 0.0], "pinhole"),
    ("equidistant", [0.1, -0.02, 0.003, -0.001], "fisheye"),
])
def test_ros_camera_info(tmp_path: Path, model: str, data: list[float], expected: str) -> None:
    path = tmp_path / "camera_info.yaml"
    path.write_text(ROS.format(model=model, n=len(data), data=data))
    calib = load_calibration(path, "ros")
    assert calib.model == expected
    assert np.allclose(calib.camera_matrix, K_TRUE)  # K, not the rectified projection matrix
    assert np.allclose(calib.dist_coeffs, data)


@pytest.mark.parametrize(("text", "fmt", "needle"), [
    (ROS.format(model="fov", n=1, data=[0.1]), "auto", "distortion_model"),
    ("camera_matrix: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n", "auto", "image_width"),
    ("image_width: 640\nimage_height: 480\n", "auto", "camera_matrix: missing"),
    ("image_width: 640\nimage_height: 480\ncamera_matrix: [1, 2]\n", "auto", "9 numbers"),
    ("image_width: 640\nimage_height: 480\ncamera_matrix: [[500, 0, 320], [0, 500, 240], "
     "[0, 0, 1]]\ndist_coeffs: [0.1, 0.2]\n", "auto", "4, 5, 8"),
    ("image_width: 640\nimage_height: 480\ncamera_matrix: [[-5, 0, 320], [0, 500, 240], "
     "[0, 0, 1]]\n", "auto", "fx, fy > 0"),
    ("image_width: 640\nimage_height: 480\ncamera_matrix: [[500, 0, 320], [0, 500, 240], "
     "[0, 0, 1]]\n", "ros", "distortion_model: missing"),
    ("- a list\n", "auto", "mapping"),
])
def test_bad_calibrations_name_the_key(tmp_path: Path, text: str, fmt: str, needle: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=needle) as err:
        load_calibration(path, fmt)  # type: ignore[arg-type]
    assert str(path) in str(err.value)


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_calibration(tmp_path / "nope.yaml")
