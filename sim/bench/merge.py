"""``homing bench`` results as files: writing and reading ``--json``, merging parts.

A long bench runs in parts (``homing bench --first-start K``); each part written
with ``--per-episode`` carries its episodes, and :func:`merge_results` makes the
result of the whole run from them (the rows computed again from every episode).
A ``--json`` name ending in ``.gz`` is written and read gzip-compressed.
"""

from __future__ import annotations

import argparse
import dataclasses
import gzip
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from sim.bench.table import EpisodeCase, format_table, summarise


def write_json(args: argparse.Namespace, result: dict[str, Any]) -> int:
    """``--json OUT``: the result (without its episodes unless ``--per-episode``); 0."""
    if args.json is not None:
        out = dict(result)
        if not args.per_episode:
            del out["per_episode"]
        text = json.dumps(out, indent=1) + "\n"
        if str(args.json) == "-":
            sys.stdout.write(text)
        elif str(args.json).endswith(".gz"):
            Path(args.json).write_bytes(gzip.compress(text.encode("utf-8"), mtime=0))
        else:
            Path(args.json).write_text(text, encoding="utf-8")
    return 0


def read_result(path: str | Path) -> dict[str, Any]:
    """A ``--json`` result file, gzip-compressed when its name ends in ``.gz``."""
    raw = Path(path).read_bytes()
    data: dict[str, Any] = json.loads(gzip.decompress(raw) if str(path).endswith(".gz") else raw)
    return data


def merge_results(parts: Sequence[dict[str, Any]], names: Sequence[str]) -> dict[str, Any]:
    """One result from runs of the same bench over different starts (``--first-start``).

    Each part must carry its episodes (``--per-episode``); the rows are computed
    again from all of them. Raises ValueError when the parts are of different
    benches, lack their episodes, or fly the same episode twice.
    """
    if not parts:
        raise ValueError("nothing to merge")
    benches = {Path(p["bench"]).name for p in parts}
    if len(benches) != 1:
        raise ValueError(f"the parts are of different benches: {sorted(benches)}")
    fields = [f.name for f in dataclasses.fields(EpisodeCase)]
    cases: list[EpisodeCase] = []
    metrics: list[dict[str, Any]] = []
    seen: dict[tuple[Any, ...], str] = {}
    for part, name in zip(parts, names, strict=True):
        if "per_episode" not in part:
            raise ValueError(f"{name}: no episodes in it (run the part with --per-episode)")
        for rec in part["per_episode"]:
            case = EpisodeCase(**{f: rec[f] for f in fields if f in rec})
            key = case.key
            if key in seen:
                raise ValueError(f"{name}: episode {key} is also in {seen[key]}")
            seen[key] = name
            cases.append(case)
            metrics.append({k: v for k, v in rec.items() if k not in fields})
    controllers = list(dict.fromkeys(c.controller for c in cases))
    return {
        "bench": parts[0]["bench"],
        "merged_from": [{"file": n, "starts": p.get("starts"), "episodes": p["episodes"],
                         "wall_s": p["wall_s"], "machine": p.get("machine")}
                        for p, n in zip(parts, names, strict=True)],
        "episodes": len(cases),
        "processes": max(int(p["processes"]) for p in parts),
        "wall_s": round(sum(float(p["wall_s"]) for p in parts), 1),
        "sim_s": round(sum(float(m["sim_time_s"]) for m in metrics), 1),
        "machine": parts[-1].get("machine"),
        "rows": summarise(cases, metrics, controllers),
        "per_episode": [{**asdict(c), **m} for c, m in zip(cases, metrics, strict=True)],
    }


def cmd_merge(args: argparse.Namespace) -> int:
    """``homing bench --merge A.json B.json ...``: one table (and ``--json``) from parts."""
    names = [str(args.bench), *(str(p) for p in args.merge_more)]
    parts = []
    for name in names:
        try:
            parts.append(read_result(name))
        except (OSError, ValueError, EOFError) as exc:
            print(f"homing bench --merge: {name}: {exc}", file=sys.stderr)
            return 2
    try:
        result = merge_results(parts, names)
    except (KeyError, TypeError, ValueError) as exc:
        print(f"homing bench --merge: {exc}", file=sys.stderr)
        return 2
    print(f"# {result['bench']}: {result['episodes']} episodes merged from {len(parts)} runs "
          f"({', '.join(names)}), wall {result['wall_s']} s in all, simulated {result['sim_s']} s")
    print(format_table(result["rows"]))
    return write_json(args, result)
