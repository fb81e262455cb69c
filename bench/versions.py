"""Print the resolved versions of the packages whose releases have broken builds before.

Run by `make versions` (and at the top of CI's log): when a fresh machine behaves differently,
the first question is which numpy, mypy, ruff, OpenCV, Zenoh and pymavlink it had, and whether
they are the ones uv.lock pins. Exit 1 if an installed version differs from the lock.
"""

from __future__ import annotations

import platform
import sys
import tomllib
from importlib import metadata
from pathlib import Path

PACKAGES = ("numpy", "mypy", "ruff", "opencv-python-headless", "eclipse-zenoh", "pymavlink",
            "msgspec", "filterpy", "pytest")
# Two builds of cv2 in one environment is what OpenCV's docs say never to do.
FORBIDDEN = ("opencv-python", "opencv-contrib-python")


def locked_versions(lock: Path) -> dict[str, set[str]]:
    """Package name -> the versions uv.lock holds (one per Python-version fork)."""
    out: dict[str, set[str]] = {}
    for pkg in tomllib.loads(lock.read_text(encoding="utf-8")).get("package", []):
        out.setdefault(pkg["name"], set()).add(str(pkg.get("version", "")))
    return out


def main() -> int:
    lock = locked_versions(Path(__file__).resolve().parents[1] / "uv.lock")
    print(f"python {platform.python_version()} on {platform.machine()} ({platform.platform()})")
    bad = 0
    for name in PACKAGES:
        try:
            got = metadata.version(name)
        except metadata.PackageNotFoundError:
            print(f"{name}: not installed")
            continue
        ok = got in lock.get(name, set())
        bad += not ok
        print(f"{name} {got}" + ("" if ok else f"  (uv.lock has {sorted(lock.get(name, []))})"))
    for name in FORBIDDEN:
        try:
            print(f"{name} {metadata.version(name)} is installed beside the headless build")
            bad += 1
        except metadata.PackageNotFoundError:
            pass
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
