"""What several ``homing`` sub-commands share (companion.cli): the ``--set`` flag, finding
and reading the file a command names, and the metrics summary and JSON of an episode."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def add_set_flag(p: argparse.ArgumentParser, kind: str) -> None:
    """``--set KEY=VALUE`` (repeatable) on a command that reads a ``kind`` file."""
    p.add_argument("--set", dest="sets", metavar="KEY=VALUE", action="append", default=[],
                   help=f"set one {kind} key, a dotted path, to a YAML value (repeatable; "
                   "e.g. control.accel_gain=4); checked as the file's own values")


def config_path(path: Path) -> Path:
    """``path``, or the shipped file it names (companion.resources.resolve_config)."""
    from companion.resources import resolve_config  # noqa: PLC0415

    return resolve_config(path)


def read_kind(path: Path, command: str, kind: Any) -> dict[str, Any]:
    from companion.filekind import read_expecting  # noqa: PLC0415

    return read_expecting(path, command, kind)


def print_summary(name: str, m: dict[str, Any]) -> None:
    verdict = "ARRIVED" if m["arrived"] else "DID NOT ARRIVE"
    when = f" in {m['time_to_arrival_s']:.1f} s" if m["time_to_arrival_s"] is not None else ""
    print(f"{name}: {verdict}{when}; final error {m['final_error_m']} m; "
          f"FOV violations {m['fov_violations']}; min FOV margin {m['min_fov_margin_deg']} deg")
    declared = (f"declared arrival {m['error_at_declaration_m']} m from home"
                if m["declared_arrived"] else "no arrival declared")
    print(f"  {declared}; path {m['path_length_m']} m for {m['straight_line_m']} m straight; "
          f"max speed {m['max_speed_mps']} m/s; setpoints {m['setpoints_sent']}")


def write_json(path: Path, data: dict[str, Any]) -> None:
    text = json.dumps(data, indent=2) + "\n"
    if str(path) == "-":
        sys.stdout.write(text)
    else:
        path.write_text(text, encoding="utf-8")
