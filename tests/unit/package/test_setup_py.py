"""setup.py: the default build is pure Python, and the compiled build (HOMING_MYPYC=1,
docs/hardware.md) is an opt-in. setup.py runs here with setuptools.setup and mypyc.build
replaced by recorders (the test environment holds neither a build nor setuptools), so nothing
is built."""

from __future__ import annotations

import runpy
import sys
import types
from typing import Any

import pytest

from tests.conftest import REPO

SETUP_PY = REPO / "setup.py"


def run_setup(monkeypatch: pytest.MonkeyPatch, env: str | None, mypyc: bool) -> dict[str, Any]:
    """The keyword arguments setup.py passes to setuptools.setup (and the modules it gave
    mypycify, under "mypycify"), with HOMING_MYPYC = ``env`` and mypyc importable or not."""
    calls: list[dict[str, Any]] = []
    setuptools = types.ModuleType("setuptools")
    setuptools.setup = lambda **kw: calls.append(kw)  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "setuptools", setuptools)
    if mypyc:
        build = types.ModuleType("mypyc.build")
        build.mypycify = lambda paths, **kw: [("compiled", tuple(paths))]  # type: ignore[attr-defined]
        monkeypatch.setitem(sys.modules, "mypyc", types.ModuleType("mypyc"))
        monkeypatch.setitem(sys.modules, "mypyc.build", build)
    else:
        monkeypatch.setitem(sys.modules, "mypyc", None)  # import fails
        monkeypatch.setitem(sys.modules, "mypyc.build", None)
    if env is None:
        monkeypatch.delenv("HOMING_MYPYC", raising=False)
    else:
        monkeypatch.setenv("HOMING_MYPYC", env)
    runpy.run_path(str(SETUP_PY), run_name="__main__")
    assert len(calls) == 1
    return calls[0]


@pytest.mark.parametrize("env", [None, "", "0", "yes"])
def test_without_the_opt_in_the_build_adds_nothing(monkeypatch: pytest.MonkeyPatch,
                                                   env: str | None) -> None:
    assert run_setup(monkeypatch, env, mypyc=True) == {}


def test_the_opt_in_compiles_the_listed_core_modules(monkeypatch: pytest.MonkeyPatch) -> None:
    kw = run_setup(monkeypatch, "1", mypyc=True)
    [(what, paths)] = kw["ext_modules"]
    assert what == "compiled"
    assert paths, "nothing to compile"
    for path in paths:
        assert (REPO / path).is_file(), path
        assert path.startswith("companion/core/"), path  # the pure core, no I/O
    assert "companion/core/safety_one.py" in paths
    assert "companion/core/field_one.py" in paths


def test_the_opt_in_without_mypyc_asks_the_frontend_for_it(monkeypatch: pytest.MonkeyPatch) -> None:
    kw = run_setup(monkeypatch, "1", mypyc=False)
    assert "ext_modules" not in kw
    assert any(r.startswith("mypy==") for r in kw["setup_requires"])
    assert any(r.startswith("numpy") for r in kw["setup_requires"])
