"""Benchmark: `homing detect` on rendered frames (issue 14): accuracy, detection, latency, CPU, loop.

Run: ``.venv/bin/python bench/detect_accuracy.py [--frames N] [--starts N] [--skip-loop]
[--skip-process] [--out NAME]``, or ``--lenses N [--refines LIST]`` for the lens study
alone (section 5; ``--lens-cpu``: its CPU per frame alone). Prints the tables and writes
``bench/results/NAME.txt`` and ``.json`` (default ``detect_accuracy``). Nothing is
asserted: these are measurements.

1. Accuracy (in-process, the pipeline ``homing detect`` runs, with the true attitude so
   that only the vision error is measured). For each frame a camera (640x480, 90 deg over
   the short side, f = 240 px) is placed at a random range 5-40 m from one marker (3 m,
   AprilTag 36h11, flat on textured ground), 25-80 deg above the horizon, and turned so
   that the marker lies a random 0-40 deg off the optical axis; with blur the camera moves
   at 3 m/s and turns at 30 deg/s over an 8 ms exposure. Error = angle between the
   published bearing (rotated into NED) and the true bearing to the marker's centre.
   Binned by range and by off-axis angle; p50/p99 in degrees, detection rate, and how
   often the error is within the claimed ``sigma_deg`` (for a 2-axis Gaussian of
   per-axis sigma, 39 % within 1 sigma and 86 % within 2). Frames whose marker is partly
   outside the picture (close and far off axis) are counted apart: detection rates are
   over markers wholly in the image. The corner refinement methods are compared on the
   same frames.
2. CPU per frame (``time.process_time``, one thread: ``cv2.setNumThreads(1)``) of the
   renderer and of the detection pipeline at 640x480, the default world's start, and the
   share of one core each needs at 30 Hz.
3. Processes (``--skip-process`` to skip): ``homing sim --camera render`` and ``homing
   detect`` on the default world for 20 s; the detector's capture -> publish latency
   (its status: p50, p99, max over the last 200 frames) and both processes' CPU share
   (``/proc/PID/stat`` utime + stime over the wall time).
4. Closed loop through pixels (``--skip-loop``): every shipped 3-D world from its own
   start and ``--starts`` random starts, in lockstep (:mod:`sim.camera.pixel_loop`)
   and with the bearing-level camera on the same start and seed: arrival, FOV
   violations, frames with a marker outside the image, T50 of each.
5. Lenses (``--lenses N``, docs/detect_distortion.md): 640x480, an ideal lens, k1 = -0.28
   and the shipped webcam calibration (configs/cameras/calibrations/usb_gimbal_calib.yaml),
   rendered at 3x and averaged (no aliasing where the lens shrinks the image); a 1.2 m
   marker at 4-10 m 15-30 deg off axis and at 10-40 m 0-30 deg; every refinement in
   undistorted coordinates (the detector given the calibration, as ``homing detect`` runs)
   and in the raw image (``X raw``, OpenCV's own, the behaviour before). N frames per lens
   and band, the same frames for every refinement.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from companion.detect.geometry import Calibration  # noqa: E402
from companion.detect.markers import MarkerDetector  # noqa: E402
from companion.detect.pipeline import BearingPipeline  # noqa: E402
from sim.camera.image_node import axis_rotation, camera_file_for, render_setup  # noqa: E402
from sim.camera.render import (  # noqa: E402
    CameraPose,
    MarkerPlate,
    MarkerRenderer,
    PinholeCamera,
    project_points,
)
from sim.lockstep.world import load_world  # noqa: E402

WORLDS = REPO / "configs" / "worlds"
RANGE_BINS = [(5, 10), (10, 20), (20, 30), (30, 40)]
OFF_BINS = [(0, 10), (10, 20), (20, 30), (30, 40)]


def look_rotation(forward: np.ndarray) -> np.ndarray:
    """R_ned_cam of a roll-free camera looking along ``forward``."""
    return axis_rotation(forward)


def random_view(rng: np.random.Generator, ranges_m: tuple[float, float] = (5.0, 40.0),
                off_deg: tuple[float, float] = (0.0, 40.0)
                ) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(position, R_ned_cam, range m, off-axis deg) with the marker at the origin."""
    rng_m = rng.uniform(*ranges_m)
    elev = math.radians(rng.uniform(25.0, 80.0))
    az = rng.uniform(-math.pi, math.pi)
    to_marker = -np.array([math.cos(elev) * math.cos(az), math.cos(elev) * math.sin(az),
                           -math.sin(elev)])
    pos = -rng_m * to_marker
    off = rng.uniform(*off_deg)
    # Turn the axis away from the marker by `off` degrees in a random direction.
    helper = np.array([0.0, 0.0, 1.0]) if abs(to_marker[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(to_marker, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(to_marker, e1)
    phi = rng.uniform(0.0, 2.0 * math.pi)
    side = math.cos(phi) * e1 + math.sin(phi) * e2
    axis = math.cos(math.radians(off)) * to_marker + math.sin(math.radians(off)) * side
    return pos, look_rotation(axis), rng_m, off


def accuracy(frames: int, blur: bool, refine: str, seed: int = 1) -> list[dict[str, float]]:
    rng = np.random.default_rng(seed)
    cam = PinholeCamera.from_fov(640, 480, 90.0)
    plate = MarkerPlate.facing_up(0, np.zeros(3), 3.0)
    renderer = MarkerRenderer(cam, [plate], "apriltag_36h11", np.random.default_rng(seed + 1))
    calib = Calibration("pinhole", 640, 480, cam.camera_matrix, np.zeros(0), "renderer")
    pipe = BearingPipeline(calib, {0: "A"}, detector_for(refine))
    rows = []
    for _ in range(frames):
        pos, rot, rng_m, off = random_view(rng)
        if blur:
            vel = rng.normal(size=3)
            vel *= 3.0 / np.linalg.norm(vel)
            omega = rng.normal(size=3)
            omega *= math.radians(30.0) / np.linalg.norm(omega)
            pose = CameraPose(pos, rot, vel, omega)
        else:
            pose = CameraPose(pos, rot)
        img = renderer.render(pose, 0.008 if blur else 0.0)
        found = pipe.process(img)
        truth = -pos / np.linalg.norm(pos)
        corners, depth = project_points(plate.corners_ned(), pos, rot, cam)
        whole = bool(np.all(depth > 0) and np.all(corners >= 0) and np.all(
            corners[:, 0] <= 639) and np.all(corners[:, 1] <= 479))
        row: dict[str, float] = {"range_m": rng_m, "off_deg": off, "detected": 0.0,
                                 "whole": float(whole)}
        if found.rays:
            b = rot @ found.rays[0].ray_cam
            row.update(detected=1.0,
                       err_deg=math.degrees(math.acos(min(1.0, float(b @ truth)))),
                       sigma_deg=math.degrees(found.rays[0].sigma_rad))
        rows.append(row)
    return rows


def table(rows: list[dict[str, float]], key: str, bins: list[tuple[int, int]], unit: str) -> list[str]:
    out = [f"| {key} {unit} | n (whole in the image) | detected | err p50 deg | err p99 deg | "
           "within 1 sigma | within 2 sigma |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for lo, hi in [*bins, (bins[0][0], bins[-1][1])]:
        sel = [r for r in rows if lo <= r[key] < hi and r["whole"]]
        det = [r for r in sel if r["detected"]]
        if not sel:
            continue
        name = f"{lo}-{hi}" if (lo, hi) != (bins[0][0], bins[-1][1]) else "all"
        if det:
            err = np.array([r["err_deg"] for r in det])
            sig = np.array([r["sigma_deg"] for r in det])
            out.append(f"| {name} | {len(sel)} | {len(det) / len(sel):.3f} | "
                       f"{np.percentile(err, 50):.3f} | {np.percentile(err, 99):.3f} | "
                       f"{np.mean(err <= sig):.2f} | {np.mean(err <= 2 * sig):.2f} |")
        else:
            out.append(f"| {name} | {len(sel)} | 0 | - | - | - | - |")
    return out


LENS_BANDS = {"4-10 m, 15-30 deg off axis": ((4.0, 10.0), (15.0, 30.0)),
              "10-40 m, 0-30 deg off axis": ((10.0, 40.0), (0.0, 30.0))}
"""The lens study's two bands: close up (a 1.2 m marker 72-180 px across) and far (18-72 px)."""
LENS_MARKER_M = 1.2
LENS_REFINES = ("contour", "subpix", "apriltag", "none", "contour raw", "subpix raw",
                "apriltag raw", "none raw")
"""``X``: refinement X in undistorted coordinates (the detector given the calibration);
``X raw``: X in the raw image (what ``homing detect`` did before)."""


def lenses() -> dict[str, Calibration]:
    """The lens study's cameras, 640x480: an ideal one, k1 = -0.28, and the shipped webcam's.

    f = 600 px for the first two: k1 = -0.28 alone folds back beyond a distorted radius
    of 0.73 (normalised), so the image's half-diagonal (400 px) must be under 0.73 f.
    """
    from companion.detect.calibration import load_calibration  # noqa: PLC0415

    k = np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])
    usb = load_calibration(REPO / "configs" / "cameras" / "calibrations" / "usb_gimbal_calib.yaml")
    return {"ideal (f 600 px)": Calibration("pinhole", 640, 480, k, np.zeros(5), "ideal"),
            "k1 -0.28 (f 600 px)": Calibration("pinhole", 640, 480, k,
                                               np.array([-0.28, 0.0, 0.0, 0.0, 0.0]), "k1"),
            "usb_gimbal_calib.yaml (k1 -0.41 k2 0.20 k3 -0.05, f 612 px)": usb}


LENS_SUPERSAMPLE = 3
"""The lens study renders at 3x and averages 3x3 blocks (sim.camera.render, ``supersample``)."""


def detector_for(refine: str) -> MarkerDetector:
    """``X`` or ``X raw`` (:data:`LENS_REFINES`) -> the detector."""
    method, _, raw = refine.partition(" ")
    return MarkerDetector(refine=method, undistort=raw != "raw")  # type: ignore[arg-type]


def lens_accuracy(frames: int, calib: Calibration, band: str, refines: tuple[str, ...],
                  seed: int = 7) -> dict[str, list[dict[str, float]]]:
    """Bearing errors on a distorted (or ideal) rendered lens, no blur, per refinement.

    Every refinement sees the same frames; a pose whose marker is not wholly in the
    image (2 px in) is drawn again (up to 50 times), so every frame counts.
    """
    rng = np.random.default_rng(seed)
    d = np.zeros(5)
    d[: min(5, calib.dist_coeffs.shape[0])] = calib.dist_coeffs[:5]
    cam = PinholeCamera(calib.width_px, calib.height_px, calib.camera_matrix, d)
    plate = MarkerPlate.facing_up(0, np.zeros(3), LENS_MARKER_M)
    renderer = MarkerRenderer(cam, [plate], "apriltag_36h11", np.random.default_rng(seed + 1),
                              supersample=LENS_SUPERSAMPLE)
    pipes = {r: BearingPipeline(calib, {0: "A"}, detector_for(r)) for r in refines}
    ranges_m, off_deg = LENS_BANDS[band]
    w, h = calib.width_px, calib.height_px
    out: dict[str, list[dict[str, float]]] = {r: [] for r in refines}
    for _ in range(frames):
        for _try in range(50):
            pos, rot, rng_m, off = random_view(rng, ranges_m, off_deg)
            corners, depth = project_points(plate.corners_ned(), pos, rot, cam)
            if (np.all(depth > 0) and np.all(corners >= 2) and np.all(corners[:, 0] <= w - 3)
                    and np.all(corners[:, 1] <= h - 3)):
                break
        else:
            continue
        img = renderer.render(CameraPose(pos, rot))
        truth = -pos / np.linalg.norm(pos)
        side = float(np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1)))
        for refine, pipe in pipes.items():
            found = pipe.process(img)
            row: dict[str, float] = {"range_m": rng_m, "off_deg": off, "detected": 0.0,
                                     "side_px": side}
            if found.rays:
                b = rot @ found.rays[0].ray_cam
                row.update(detected=1.0,
                           err_deg=math.degrees(math.acos(min(1.0, float(b @ truth)))),
                           sigma_deg=math.degrees(found.rays[0].sigma_rad))
            out[refine].append(row)
    return out


def lens_study(frames: int, refines: tuple[str, ...] = LENS_REFINES) -> tuple[list[str], Any]:
    """The distortion table: per lens, band and refinement (docs/detect_distortion.md)."""
    lines = [f"## lenses: {frames} frames per lens and band (the same frames for every "
             f"refinement), no blur, rendered at {LENS_SUPERSAMPLE}x, a {LENS_MARKER_M} m "
             "AprilTag 36h11 flat on textured ground", "",
             "| lens | band | refine | detected | err p50 deg | p99 deg | max deg | "
             "sigma p50 deg | within 2 sigma | max err / sigma |",
             "| --- " * 10 + "|"]
    out: dict[str, Any] = {}
    for lens, calib in lenses().items():
        for band in LENS_BANDS:
            per = lens_accuracy(frames, calib, band, refines)
            for refine, rows in per.items():
                out[f"{lens} | {band} | {refine}"] = rows
                det = [r for r in rows if r["detected"]]
                if not det:
                    lines.append(f"| {lens} | {band} | {refine} | 0 | - | - | - | - | - | - |")
                    continue
                err = np.array([r["err_deg"] for r in det])
                sig = np.array([r["sigma_deg"] for r in det])
                lines.append(
                    f"| {lens} | {band} | {refine} | {len(det) / len(rows):.3f} | "
                    f"{np.percentile(err, 50):.3f} | {np.percentile(err, 99):.3f} | "
                    f"{err.max():.3f} | {np.percentile(sig, 50):.3f} | "
                    f"{np.mean(err <= 2 * sig):.2f} | {np.max(err / sig):.1f} |")
                print(lines[-1], flush=True)
    return [*lines, ""], out


def lens_cpu(n: int = 60) -> list[str]:
    """CPU per frame (process time, one thread) of the pipeline, patch vs raw refinement.

    Each lens of :func:`lenses`, the camera 9 m up looking down at three 1.2 m markers
    (about 80 px across; the markers in view are counted).
    """
    cv2.setNumThreads(1)
    lines = ["## lenses: detect pipeline CPU per 640x480 frame, one thread (process time)", "",
             "| lens | refine | markers found | ms per frame |", "| --- | --- | --- | --- |"]
    for lens, calib in lenses().items():
        d = np.zeros(5)
        d[: min(5, calib.dist_coeffs.shape[0])] = calib.dist_coeffs[:5]
        cam = PinholeCamera(calib.width_px, calib.height_px, calib.camera_matrix, d)
        plates = [MarkerPlate.facing_up(i, np.array([x, y, 0.0]), LENS_MARKER_M)
                  for i, (x, y) in enumerate([(-2.0, -2.0), (2.5, 1.0), (0.0, 3.0)])]
        renderer = MarkerRenderer(cam, plates, "apriltag_36h11", np.random.default_rng(0))
        pose = CameraPose(np.array([0.0, 0.0, -9.0]), np.eye(3))
        imgs = [renderer.render(pose) for _ in range(n)]
        for refine in ("contour", "contour raw"):
            pipe = BearingPipeline(calib, {0: "A", 1: "B", 2: "C"}, detector_for(refine))
            found = len(pipe.process(imgs[0]).rays)
            c0 = time.process_time()
            for img in imgs:
                pipe.process(img)
            ms = 1000.0 * (time.process_time() - c0) / n
            lines.append(f"| {lens} | {refine} | {found} | {ms:.2f} |")
    cv2.setNumThreads(-1)
    return [*lines, ""]


def cpu_per_frame(n: int = 150) -> dict[str, float]:
    cv2.setNumThreads(1)
    world = load_world(WORLDS / "default.yaml")
    setup = render_setup(world)
    renderer = MarkerRenderer(setup.camera, setup.plates, "apriltag_36h11",
                              np.random.default_rng(0))
    calib = Calibration("pinhole", 640, 480, setup.camera.camera_matrix, np.zeros(0))
    pipe = BearingPipeline(calib, {0: "A", 1: "B", 2: "C"}, MarkerDetector())
    b = world.landmarks_m - world.start_m
    axis = (b / np.linalg.norm(b, axis=1, keepdims=True)).sum(axis=0)
    pose = CameraPose(world.start_m, axis_rotation(axis / np.linalg.norm(axis)),
                      np.array([1.0, 0.5, 0.0]), np.array([0.0, 0.0, 0.2]))
    renderer.render(pose, 0.008)
    c0 = time.process_time()
    imgs = [renderer.render(pose, 0.008) for _ in range(n)]
    c1 = time.process_time()
    for img in imgs:
        pipe.process(img)
    c2 = time.process_time()
    jpeg0 = time.process_time()
    for img in imgs[:50]:
        cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
    jpeg1 = time.process_time()
    cv2.setNumThreads(-1)
    return {"render_ms": 1000 * (c1 - c0) / n, "detect_ms": 1000 * (c2 - c1) / n,
            "jpeg_ms": 1000 * (jpeg1 - jpeg0) / 50}


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def proc_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def processes(seconds: float) -> dict[str, Any]:
    """homing sim --camera render + homing detect as processes; latency and CPU."""
    tmp = Path(tempfile.mkdtemp(prefix="detect_bench_"))
    zs, zd = free_port(socket.SOCK_STREAM), free_port(socket.SOCK_STREAM)
    mav, att = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_DGRAM)
    raw = yaml.safe_load((WORLDS / "default.yaml").read_text())
    raw.update(mission=str(REPO / "configs" / "missions" / "default.yaml"),
               mavlink={"url": f"udpout:127.0.0.1:{mav}", "flavour": "ardupilot"},
               zenoh={"listen": [f"tcp/127.0.0.1:{zs}"]})
    (tmp / "world.yaml").write_text(yaml.safe_dump(raw))
    world = load_world(tmp / "world.yaml")
    cam = camera_file_for(world, source="zenoh:homing/camera/image",
                          mavlink_url=f"udpin:127.0.0.1:{att}",
                          zenoh={"connect": [f"tcp/127.0.0.1:{zs}"],
                                 "listen": [f"tcp/127.0.0.1:{zd}"]})
    (tmp / "camera.yaml").write_text(yaml.safe_dump(cam))
    py = [sys.executable, "-m", "companion.cli"]
    sim = subprocess.Popen([*py, "sim", str(tmp / "world.yaml"), "--camera", "render", "--gcs",
                            f"udpout:127.0.0.1:{att}", "--duration", str(seconds + 8)],
                           stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    time.sleep(2.0)
    det = subprocess.Popen([*py, "detect", str(tmp / "camera.yaml"), "--duration", str(seconds),
                            "--json", str(tmp / "final.json"), "--quiet"],
                           stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    time.sleep(3.0)  # start-up (imports, the first gimbal samples) is not measured
    c_sim0, c_det0, w0 = proc_cpu_s(sim.pid), proc_cpu_s(det.pid), time.monotonic()
    time.sleep(seconds - 5.0)
    c_sim1, c_det1, w1 = proc_cpu_s(sim.pid), proc_cpu_s(det.pid), time.monotonic()
    det.wait(30)
    sim.terminate()
    sim.wait(10)
    final = json.loads((tmp / "final.json").read_text())
    return {"sim_cpu_share": (c_sim1 - c_sim0) / (w1 - w0),
            "detect_cpu_share": (c_det1 - c_det0) / (w1 - w0), "final": final}


def closed_loop(starts: int) -> list[dict[str, Any]]:
    from sim.camera.pixel_loop import run_pixel_episode  # noqa: PLC0415
    from sim.lockstep.engine import EpisodeSpec, run_episode  # noqa: PLC0415
    from sim.lockstep.scenarios import random_starts  # noqa: PLC0415

    out = []
    for name in ("default", "four_10m", "six", "near_coincident", "paper_fig3_3d"):
        world = load_world(WORLDS / f"{name}.yaml")
        points = [None, *random_starts(world, starts, seed=14)] if starts else [None]
        for n, start in enumerate(points):
            spec = EpisodeSpec(world=world, seed=n, start_m=start)
            t0 = time.perf_counter()
            px = run_pixel_episode(spec)
            wall = time.perf_counter() - t0
            bm = run_episode(spec).metrics
            m = px.metrics
            out.append({"world": name, "start": n, "arrived": m["arrived"],
                        "t_arrival_s": m["time_to_arrival_s"],
                        "declared": m["declared_arrived"],
                        "err_at_declaration_m": m["error_at_declaration_m"],
                        "fov_violations": m["fov_violations"],
                        "bearing_arrived": bm["arrived"], "bearing_t_s": bm["time_to_arrival_s"],
                        "bearing_fov_violations": bm["fov_violations"], "wall_s": wall,
                        **px.pixels.summary()})
            print(f"  {name} start {n}: pixels {m['arrived']} {m['time_to_arrival_s']} s, "
                  f"bearing {bm['arrived']} {bm['time_to_arrival_s']} s", flush=True)
    return out


def loop_table(rows: list[dict[str, Any]]) -> list[str]:
    out = ["| world | starts | arrived (pixels) | declared | FOV viol | frames with a marker "
           "outside | detection rate | T50 pixels s | arrived (bearings) | T50 bearings s | "
           "bearing err p50 / p99 deg |", "| --- " * 11 + "|"]
    for name in dict.fromkeys(r["world"] for r in rows):
        sel = [r for r in rows if r["world"] == name]
        tp = [r["t_arrival_s"] for r in sel if r["t_arrival_s"] is not None]
        tb = [r["bearing_t_s"] for r in sel if r["bearing_t_s"] is not None]
        p50 = np.median([r["bearing_err_p50_deg"] for r in sel])
        p99 = max(r["bearing_err_p99_deg"] for r in sel)
        out.append(
            f"| {name} | {len(sel)} | {sum(r['arrived'] for r in sel)} | "
            f"{sum(bool(r['declared']) for r in sel)} | {sum(r['fov_violations'] for r in sel)} | "
            f"{sum(r['frames_marker_outside'] for r in sel)} | "
            f"{np.mean([r['detection_rate'] for r in sel]):.3f} | "
            f"{np.median(tp) if tp else float('nan'):.1f} | "
            f"{sum(r['bearing_arrived'] for r in sel)} | "
            f"{np.median(tb) if tb else float('nan'):.1f} | {p50:.3f} / {p99:.3f} |")
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=2000, help="frames per accuracy case (2000)")
    p.add_argument("--starts", type=int, default=4, help="random starts per world (4)")
    p.add_argument("--skip-loop", action="store_true")
    p.add_argument("--skip-process", action="store_true")
    p.add_argument("--seconds", type=float, default=20.0, help="process run length (20)")
    p.add_argument("--out", default="detect_accuracy")
    p.add_argument("--lenses", type=int, default=0, metavar="N",
                   help="only the lens study (distorted lenses), N frames per case")
    p.add_argument("--refines", default=",".join(LENS_REFINES),
                   help="refinements of the lens study, comma-separated")
    p.add_argument("--lens-cpu", action="store_true",
                   help="only the lens study's CPU per frame (patch against raw refinement)")
    args = p.parse_args()
    lines = [f"# bench/detect_accuracy.py {' '.join(sys.argv[1:])}",
             f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
             f"load average at start {os.getloadavg()[0]:.1f}; OpenCV {cv2.__version__}", ""]
    result: dict[str, Any] = {"args": vars(args)}
    if args.lens_cpu:
        text = "\n".join([*lines, *lens_cpu()]) + "\n"
        (REPO / "bench" / "results" / f"{args.out}.txt").write_text(text)
        print(text)
        return
    if args.lenses:
        study, result["lenses"] = lens_study(args.lenses, tuple(args.refines.split(",")))
        lines += [*study, *lens_cpu()]
        text = "\n".join(lines) + "\n"
        (REPO / "bench" / "results" / f"{args.out}.txt").write_text(text)
        (REPO / "bench" / "results" / f"{args.out}.json").write_text(
            json.dumps(result, indent=1, default=float))
        print(text)
        return
    for blur in (False, True):
        rows = accuracy(args.frames, blur, "contour")
        result[f"accuracy_blur_{blur}"] = rows
        part = sum(1 for r in rows if not r["whole"])
        lines += [f"## accuracy, refine contour (the default), {'with' if blur else 'without'} "
                  f"motion blur ({args.frames} frames; {part} with the marker partly outside the "
                  "image are left out, of which "
                  f"{sum(1 for r in rows if not r['whole'] and r['detected'])} were detected)", ""]
        lines += [*table(rows, "range_m", RANGE_BINS, "m"), ""]
        lines += [*table(rows, "off_deg", OFF_BINS, "deg"), ""]
        print("\n".join(lines[-14:]), flush=True)
    lines += ["## corner refinement (no blur, same frames, all ranges)", "",
              "| refine | detected | err p50 deg | err p99 deg |", "| --- | --- | --- | --- |"]
    for refine in ("contour", "subpix", "apriltag", "none", "contour raw"):
        rows = [r for r in accuracy(min(args.frames, 1000), False, refine) if r["whole"]]
        det = [r for r in rows if r["detected"]]
        err = np.array([r["err_deg"] for r in det])
        lines.append(f"| {refine} | {len(det) / len(rows):.3f} | {np.percentile(err, 50):.3f} | "
                     f"{np.percentile(err, 99):.3f} |")
    lines.append("")
    cpu = cpu_per_frame()
    result["cpu"] = cpu
    lines += ["## CPU per 640x480 frame, one thread (process time)", "",
              f"render {cpu['render_ms']:.2f} ms ({cpu['render_ms'] * 30 / 10:.1f} % of a core "
              f"at 30 Hz), detect pipeline {cpu['detect_ms']:.2f} ms "
              f"({cpu['detect_ms'] * 30 / 10:.1f} %), JPEG encode {cpu['jpeg_ms']:.2f} ms", ""]
    if not args.skip_process:
        pr = processes(args.seconds)
        result["processes"] = pr
        f = pr["final"]
        lines += ["## processes: homing sim --camera render + homing detect, default world", "",
                  f"frames {f['frames']}, published {f['published']}, fps {f['fps']}, "
                  f"rejected {f['rejected']}, skipped {f['frames_skipped']}",
                  f"capture -> publish latency ms (last 200 frames): {f['latency_ms']}",
                  f"CPU share: sim (physics + render + publish) {100 * pr['sim_cpu_share']:.1f} %, "
                  f"detect {100 * pr['detect_cpu_share']:.1f} % of one core", ""]
    if not args.skip_loop:
        rows = closed_loop(args.starts)
        result["closed_loop"] = rows
        lines += ["## closed loop through pixels (lockstep), against the bearing-level camera "
                  "on the same starts and seeds", "", *loop_table(rows), ""]
    text = "\n".join(lines) + "\n"
    print(text)
    results = REPO / "bench" / "results"
    (results / f"{args.out}.txt").write_text(text)
    (results / f"{args.out}.json").write_text(json.dumps(result, indent=1, default=float))


if __name__ == "__main__":
    main()
