"""Cost of the gimbal's enclosing-cone aim (companion/core/aim.py) against the mean rule.

One vehicle per call (as ``homing fly`` and the scalar lockstep call it, 2000 calls, p50 and
p99) and 1000 episodes in one call (the batched engine), k = 3, 4, 8, 16 landmarks.
Run: ``.venv/bin/python bench/aim_cost.py`` (results: bench/results/aim_cost.txt).
"""

from __future__ import annotations

import timeit

import numpy as np

from companion.core.aim import enclosing_axis_batch
from companion.core.control import gimbal_axis_batch


def main() -> None:
    rng = np.random.default_rng(0)
    for k in (3, 4, 8, 16):
        u = rng.normal(size=(k, 3)) * 0.3 + np.array([0.0, 0.0, 1.0])
        u /= np.linalg.norm(u, axis=1)[:, None]
        m = np.ones(k, dtype=bool)
        t = sorted(timeit.repeat(lambda u=u, m=m: enclosing_axis_batch(u, m), number=1,
                                 repeat=2000))
        tm = sorted(timeit.repeat(lambda u=u, m=m: gimbal_axis_batch(u, m), number=1,
                                  repeat=2000))
        ub = np.broadcast_to(u, (1000, k, 3)).copy()
        mb = np.ones((1000, k), dtype=bool)
        tb = min(timeit.repeat(lambda ub=ub, mb=mb: enclosing_axis_batch(ub, mb), number=1,
                               repeat=5))
        print(f"k={k:2d}: enclosing p50 {t[1000] * 1e6:5.0f} us, p99 {t[1980] * 1e6:5.0f} us "
              f"(mean rule p50 {tm[1000] * 1e6:3.0f} us); 1000 episodes in one call: "
              f"{tb * 1e3:6.1f} ms")


if __name__ == "__main__":
    main()
