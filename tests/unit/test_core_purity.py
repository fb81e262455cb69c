"""Meta-test: companion/core stays pure (DESIGN.md): no I/O, threads or clocks."""

from __future__ import annotations

import ast
from pathlib import Path

CORE = Path(__file__).resolve().parents[2] / "companion" / "core"
FORBIDDEN = {"socket", "threading", "asyncio", "time", "zenoh", "pymavlink.mavutil", "select",
             "subprocess", "multiprocessing"}


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def test_core_imports_no_io_thread_or_clock() -> None:
    files = sorted(CORE.glob("*.py"))
    assert len(files) >= 5
    bad = {
        f"{f.name}: {name}"
        for f in files
        for name in imported_modules(f)
        if name in FORBIDDEN or name.split(".")[0] in FORBIDDEN - {"pymavlink.mavutil"}
    }
    assert not bad, bad


def test_purity_scan_catches_a_forbidden_import(tmp_path: Path) -> None:
    sample = tmp_path / "x.py"
    sample.write_text("import numpy\nfrom pymavlink import mavutil\nimport time\n")
    names = imported_modules(sample)
    assert "pymavlink.mavutil" in names and "time" in names
