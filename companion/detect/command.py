"""The ``homing detect`` sub-command: its flags, and the hand-over to the node.

Kept apart from :mod:`companion.detect.node` so that building the ``homing`` parser
does not import OpenCV.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
from pathlib import Path
from types import FrameType
from typing import Any

from companion.argtypes import positive_float, positive_int
from companion.errors import ConfigError

SOURCE_TIMEOUT_S = 30.0
"""How long ``homing detect`` retries a source that has never opened before it gives up."""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``homing detect`` sub-command."""
    p = sub.add_parser("detect", help="camera frames -> fiducial bearings on Zenoh",
                       description="Read frames (a camera, a video file, a stream, a GStreamer "
                       "pipeline or the simulator's Zenoh image key), detect the markers of the "
                       "camera file, and publish their calibrated bearings (docs/interfaces.md) "
                       "with the camera attitude at capture time. See docs/detect.md.")
    p.add_argument("camera", type=Path, help="camera YAML file")
    p.add_argument("--source", default=None, metavar="URL",
                   help="override the camera file's source (/dev/video0, 0, FILE, rtsp://..., "
                        "a GStreamer pipeline, zenoh:KEY)")
    p.add_argument("--no-realtime", action="store_true",
                   help="video files: read as fast as frames decode instead of at their rate")
    p.add_argument("--max-frames", type=positive_int, default=None, metavar="N",
                   help="stop after N frames")
    p.add_argument("--duration", type=positive_float, default=None, metavar="S",
                   help="stop after S seconds")
    p.add_argument("--source-timeout", type=positive_float, default=SOURCE_TIMEOUT_S,
                   metavar="S", help="exit with status 1 if the source has not opened once "
                   f"within S seconds, retrying every 2 s (default {SOURCE_TIMEOUT_S:g}); a "
                   "source that opened and dropped out is reopened for as long as it takes")
    p.add_argument("--set", dest="sets", metavar="KEY=VALUE", action="append", default=[],
                   help="set one camera file key, a dotted path, to a YAML value (repeatable; "
                   "e.g. markers.size_m=0.3); checked as the file's own values")
    p.add_argument("--json", type=Path, default=None, metavar="OUT",
                   help="write the final status (counters, latency) as JSON")
    p.add_argument("--quiet", action="store_true", help="only warnings on stderr")
    p.set_defaults(func=cmd_detect)


def cmd_detect(args: argparse.Namespace) -> int:
    """``homing detect CAMERA``: exit 0 at the end of a file, on a signal or a limit; 1 if
    the source never opened (``--source-timeout``)."""
    from companion.extras import require  # noqa: PLC0415

    require("cv2")
    from companion.detect.camera_file import build_camera  # noqa: PLC0415 (OpenCV)
    from companion.detect.node import run_detect  # noqa: PLC0415
    from companion.detect.sources import SourceNeverOpened  # noqa: PLC0415
    from companion.filekind import read_expecting  # noqa: PLC0415
    from companion.io import zenoh_refusals  # noqa: PLC0415
    from companion.overrides import parse_set, validated  # noqa: PLC0415
    from companion.resources import resolve_config  # noqa: PLC0415

    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="homing detect: %(message)s")
    path = resolve_config(args.camera)
    raw = read_expecting(path, "detect", "camera")
    sets = [parse_set(text) for text in args.sets]
    setup = validated(lambda r: build_camera(r, str(path), path.resolve().parent), raw,
                      str(path), sets)
    check_camera_endpoints(setup.file, str(path))
    from companion.security_report import zenoh_security  # noqa: PLC0415

    for text in zenoh_security(setup.zenoh)[1]:  # an open endpoint another computer reaches
        logging.getLogger("companion.detect").warning("%s", text)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    tap = zenoh_refusals.install_for(setup.zenoh)  # the camera often listens (docs/security.md)
    try:
        final = run_detect(setup, source_url=args.source,
                           realtime=False if args.no_realtime else None, stop=stop,
                           max_frames=args.max_frames, duration_s=args.duration,
                           source_timeout_s=args.source_timeout)
    except ConnectionError as exc:
        raise ConfigError(str(exc)) from None
    except SourceNeverOpened as exc:
        print(f"homing detect: {exc}", file=sys.stderr)
        return 1
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if tap is not None:
            tap.close()
    print(f"homing detect: {final['frames']} frames, {final['published']} published, "
          f"detections {final['detections']}, rejected {final['rejected']}, latency ms "
          f"{final['latency_ms']}", file=sys.stderr)
    if args.json is not None:
        args.json.write_text(json.dumps(final, indent=2) + "\n", encoding="utf-8")
    return 0


def check_camera(path: Path) -> int:
    """``homing check CAMERA.yaml``: load it as ``homing detect`` does (calibration, markers,
    attitude) and check its endpoints; print what it maps; exit 0 (bad input raises)."""
    from companion.extras import require  # noqa: PLC0415

    require("cv2", "checking a camera file")
    from companion.detect.camera_file import load_camera  # noqa: PLC0415

    setup = load_camera(path)
    check_camera_endpoints(setup.file, str(path))
    cal = setup.calibration
    ids = ", ".join(f"{mid} -> {lid}" for mid, lid in sorted(setup.marker_ids.items()))
    print(f"{path}: camera OK (source {setup.file.source}, {cal.width_px}x{cal.height_px} "
          f"{cal.model}, {setup.file.markers.dictionary} markers {ids}, attitude from "
          f"{setup.attitude.source})")
    from companion.detect.node import attitude_signing_key  # noqa: PLC0415
    from companion.security_report import zenoh_security  # noqa: PLC0415

    summary, warnings = zenoh_security(setup.zenoh)
    if setup.file.attitude.mavlink_url is not None:
        signed = "signed" if attitude_signing_key(setup) is not None else "unsigned"
        summary += f"; attitude MAVLink {signed}"
    print(f"  security (docs/security.md): {summary}")
    for text in warnings:
        print(f"  warning: {text}")
    return 0


def check_camera_endpoints(cf: Any, source: str) -> None:
    """The camera file's MAVLink URL and Zenoh locators, as a mission's are checked."""
    from companion.endpoints import check_mavlink, check_zenoh  # noqa: PLC0415

    if cf.attitude.mavlink_url is not None:
        check_mavlink(source, "attitude.mavlink_url", cf.attitude.mavlink_url)
    check_zenoh(source, "zenoh.connect", list(cf.zenoh.connect), listen=False)
    check_zenoh(source, "zenoh.listen", list(cf.zenoh.listen), listen=True)
