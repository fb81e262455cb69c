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

from companion.errors import ConfigError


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
    p.add_argument("--max-frames", type=int, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument("--json", type=Path, default=None, metavar="OUT",
                   help="write the final status (counters, latency) as JSON")
    p.add_argument("--quiet", action="store_true", help="only warnings on stderr")
    p.set_defaults(func=cmd_detect)


def cmd_detect(args: argparse.Namespace) -> int:
    """``homing detect CAMERA``: exit 0 at the end of a file, on a signal or a limit."""
    from companion.detect.camera_file import load_camera  # noqa: PLC0415 (OpenCV)
    from companion.detect.node import run_detect  # noqa: PLC0415

    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="homing detect: %(message)s")
    setup = load_camera(args.camera)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        final = run_detect(setup, source_url=args.source,
                           realtime=False if args.no_realtime else None, stop=stop,
                           max_frames=args.max_frames, duration_s=args.duration)
    except ConnectionError as exc:
        raise ConfigError(str(exc)) from None
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    print(f"homing detect: {final['frames']} frames, {final['published']} published, "
          f"detections {final['detections']}, rejected {final['rejected']}, latency ms "
          f"{final['latency_ms']}", file=sys.stderr)
    if args.json is not None:
        args.json.write_text(json.dumps(final, indent=2) + "\n", encoding="utf-8")
    return 0
