"""The build script, for one opt-in: a compiled per-tick core (docs/hardware.md, "Compiled build").

pyproject.toml describes the package; without ``HOMING_MYPYC=1`` this script adds nothing and
the build is the pure-Python one (``make install``, ``make wheel-check``: no compiler needed).
With ``HOMING_MYPYC=1`` the modules in :data:`COMPILED` are compiled to C extensions by mypyc
(part of mypy; they are mypy --strict clean) and installed beside their sources, which Python
then imports instead: ``make install-compiled``, or on a companion computer
``HOMING_MYPYC=1 pip install .`` from a checkout (a C compiler and the Python headers needed).
The choice of modules and what it measured: docs/benchmarks.md, "A compiled per-tick core".
"""

from __future__ import annotations

import os

from setuptools import setup

COMPILED = [
    # the law's float field (not companion/core/field.py, the batched field: mypyc reads
    # numpy's stubs as a fixed shape for a bare np.ndarray annotation there and its runtime
    # check rejects a batch's shape, tests/unit/core/test_field_batch.py)
    "companion/core/field_one.py",
    # the safety filter's float path and its estimators
    "companion/core/estimator_one.py",
    "companion/core/safety_one.py",
    "companion/core/safety.py",
    # the tracker: the float estimate (predict_floats) and both engines' classes (the stacked
    # one subclasses the per-landmark one's parameters, so the two compile together)
    "companion/core/tracker.py",
    "companion/core/stacked_tracker.py",
    # the law's step, its control terms, the arrival monitor and the supervisor
    "companion/core/homing.py",
    "companion/core/control.py",
    "companion/core/measurement.py",
    "companion/core/arrival.py",
    "companion/core/supervisor.py",
]
"""Source files compiled with ``HOMING_MYPYC=1``, all in one group (calls between them are
native)."""

BUILD_REQUIRES = ["mypy==2.5.0", "numpy>=1.26"]
"""What the compiling build needs beyond setuptools: mypy (mypyc; the version uv.lock pins)
and numpy, whose type stubs mypyc checks the modules against."""

if os.environ.get("HOMING_MYPYC") == "1":
    try:
        from mypyc.build import mypycify
    except ImportError:
        # An isolated build's first pass (get_requires_for_build_wheel): ask the frontend
        # (pip, uv) for the compiler's requirements; the build itself runs with them.
        setup(setup_requires=BUILD_REQUIRES)
    else:
        setup(ext_modules=mypycify(COMPILED, opt_level="3"))
else:
    setup()
