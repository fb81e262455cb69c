"""The mutation score per module, from mutmut's results (``make mutate``; docs/testing.md).

Reads ``mutants/**/*.py.meta`` (what ``mutmut run`` leaves: an exit code per mutant) and
``tests/mutation/equivalent.md`` (the surviving mutants that no test can kill, each with its
reason), and prints one row per module: mutants, killed (a test failed, or the mutant ran
past its timeout), survived, equivalent, not run, and the score

    killed / (mutants run - equivalent)

(a timeout counts as killed, and is shown apart) against the targets of issue 11: 90 % in
companion/core and companion/protocol, 80 % in the mock autopilot's rules. Survivors that
are not listed as equivalent are printed by name (``mutmut show NAME`` shows the diff).
Exit status 1 when a module with results misses its target or an unlisted survivor
remains; listed names that are no longer survivors (killed by a new test, or renumbered by
a code change) are reported so the list stays true.

    .venv/bin/python tests/mutation/score.py [--markdown]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EQUIVALENT = Path(__file__).resolve().parent / "equivalent.md"
FAILED = {1, 3}  # a test failed (3: pytest's internal error, as mutmut counts it)
TIMEOUT = {-24, 24, 36, 152, 255}  # ran past its time limit (SIGXCPU): counted as detected
# SIGKILL: the test run was killed from outside, in practice an endless loop whose memory grew
# until the kernel killed it (stacked_tracker update__mutmut_39 appends a pass per turn); mutmut
# calls it "segfault". The tests did not pass: detected, and shown with the timeouts.
TIMEOUT |= {-9, 137}
KILLED = FAILED | TIMEOUT
SURVIVED = 0
MOCK_RULES = ("sim.autopilot.mock", "sim.autopilot.guidance", "sim.autopilot.commands")
NAME = re.compile(r"`([\w.]+__mutmut_\d+)`")


def target(module: str) -> float:
    return 0.8 if module in MOCK_RULES else 0.9


def equivalent_names(path: Path = EQUIVALENT) -> set[str]:
    """Mutant names written in backticks in the equivalent list."""
    return set(NAME.findall(path.read_text(encoding="utf-8"))) if path.exists() else set()


def results(mutants_dir: Path) -> dict[str, dict[str, int | None]]:
    """module -> {mutant name: exit code (None: not run)} from mutmut's meta files."""
    out: dict[str, dict[str, int | None]] = {}
    for meta in sorted(mutants_dir.rglob("*.py.meta")):
        try:
            codes = json.loads(meta.read_text(encoding="utf-8"))["exit_code_by_key"]
        except (json.JSONDecodeError, KeyError):
            print(f"{meta}: unreadable (a run is writing it?), skipped", file=sys.stderr)
            continue
        if codes:
            module = ".".join(meta.relative_to(mutants_dir).with_suffix("").with_suffix("").parts)
            out[module] = codes
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mutants", type=Path, default=ROOT / "mutants")
    ap.add_argument("--markdown", action="store_true", help="a table for docs/testing.md")
    args = ap.parse_args(argv)
    if not args.mutants.is_dir():
        print(f"{args.mutants}: no mutmut results (run make mutate)", file=sys.stderr)
        return 2
    listed = equivalent_names()
    rows, unlisted, stale, failing = [], [], [], []
    survivors_all: set[str] = set()
    for module, codes in results(args.mutants).items():
        count = Counter("not run" if c is None else "killed" if c in KILLED
                        else "survived" if c == SURVIVED else "other" for c in codes.values())
        timeouts = sum(c in TIMEOUT for c in codes.values())
        survivors = {n for n, c in codes.items() if c == SURVIVED}
        survivors_all |= survivors
        equivalent = survivors & listed
        unlisted += sorted(survivors - listed)
        stale += sorted(n for n in listed if n in codes and codes[n] is not None
                        and codes[n] != SURVIVED)
        run = len(codes) - count["not run"]
        denominator = run - len(equivalent)
        score = count["killed"] / denominator if denominator else None
        if score is not None and score < target(module):
            failing.append(module)
        rows.append((module, len(codes), count["killed"], timeouts, count["survived"],
                     len(equivalent), count["not run"], count["other"], score))
    head = ("module", "mutants", "killed", "of which timeout", "survived", "equivalent",
            "not run", "other", "score")
    if args.markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + " --- |" * len(head))
    else:
        short = ("mutants", "killed", "timeout", "survived", "equivalent", "not run", "other",
                 "score")
        print(f"{head[0]:<36}" + "".join(f"{h:>11}" for h in short))
    for module, *nums, score in rows:
        text = "-" if score is None else f"{100 * score:.1f} %"
        if args.markdown:
            print(f"| `{module}` | " + " | ".join(str(n) for n in nums) + f" | {text} |")
        else:
            print(f"{module:<36}" + "".join(f"{n:>11}" for n in nums) + f"{text:>11}")
    for name in unlisted:
        print(f"survived, not listed as equivalent: {name}")
    for name in stale:
        print(f"listed as equivalent but not a survivor now: {name}")
    missing = sorted(n for n in listed if not any(n.startswith(m + ".") for m, *_ in rows))
    for name in missing:
        print(f"listed as equivalent, no such module in the results: {name}")
    for module in failing:
        print(f"below target ({100 * target(module):.0f} %): {module}")
    return 1 if failing or unlisted else 0


if __name__ == "__main__":
    raise SystemExit(main())
