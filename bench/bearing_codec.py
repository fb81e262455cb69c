"""Benchmark: decode time of a 16-detection bearings payload (docs/interfaces.md).

Run: ``.venv/bin/python bench/bearing_codec.py``. Prints microseconds per
decode for ``ned`` and ``camera`` frames and per encode; asserts nothing.
"""

from __future__ import annotations

import math
import timeit

import numpy as np

from companion.core.types import BearingFrame, Detection
from companion.protocol.bearing_codec import decode_bearings, encode_bearings

N_DETECTIONS = 16
REPEAT = 7
NUMBER = 5000


def sample_frame(rng: np.random.Generator) -> BearingFrame:
    """A frame of 16 random unit bearings with ids L0..L15, half with sigma."""
    rows = rng.normal(size=(N_DETECTIONS, 3))
    rows /= np.linalg.norm(rows, axis=1, keepdims=True)
    dets = tuple(
        Detection(f"L{i}", rows[i], math.radians(0.3) if i % 2 else None)
        for i in range(N_DETECTIONS)
    )
    return BearingFrame(stamp_s=1765540000.123, detections=dets)


def best_us(fn: object) -> float:
    """Best-of-REPEAT mean time per call, microseconds."""
    times = timeit.repeat(fn, number=NUMBER, repeat=REPEAT)  # type: ignore[arg-type]
    return min(times) / NUMBER * 1e6


def main() -> None:
    frame = sample_frame(np.random.default_rng(0))
    ned = encode_bearings(frame)
    q = np.array([math.cos(0.2), 0.1, math.sin(0.2), 0.0])
    q /= np.linalg.norm(q)
    cam = encode_bearings(frame, "camera", q)
    print(f"command: .venv/bin/python bench/bearing_codec.py  ({N_DETECTIONS} detections, "
          f"{len(ned)} bytes ned, {len(cam)} bytes camera)")
    print(f"{'operation':<24}{'us per call':>12}")
    print(f"{'decode ned':<24}{best_us(lambda: decode_bearings(ned)):>12.1f}")
    print(f"{'decode camera':<24}{best_us(lambda: decode_bearings(cam)):>12.1f}")
    print(f"{'encode ned':<24}{best_us(lambda: encode_bearings(frame)):>12.1f}")


if __name__ == "__main__":
    main()
