"""``homing log FILE [TRUTH]``: summarise, plot or convert a flight log (either format).

``homing log out/demo/flight.mcap out/demo/truth.mcap`` prints the states and how long
each lasted, the arrival (and, with the truth, how far from home it was declared), the
margins and the faults; ``--plot PNG`` draws the flight; ``--json OUT`` writes the summary;
``--to-mcap FILE.jsonl`` converts a JSONL log to MCAP (``FILE.mcap`` beside it, or ``-o``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from companion.errors import ConfigError


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("log", help="summarise, plot or convert a flight log (MCAP or JSONL)",
                       description="Read flight logs (homing fly --log FILE.mcap or FILE.jsonl; "
                       "a demo's truth.mcap beside it gives the true distances) and print a "
                       "summary: the states and their durations, the arrival and the error at "
                       "the declaration where the truth is known, margins and faults.")
    p.add_argument("files", type=Path, nargs="+", metavar="FILE",
                   help="flight log (.mcap or .jsonl), and optionally the truth log")
    p.add_argument("--plot", type=Path, metavar="PNG", help="draw the flight (needs homing[sim])")
    p.add_argument("--json", type=Path, metavar="OUT", help="write the summary as JSON ('-': stdout)")
    p.add_argument("--to-mcap", action="store_true",
                   help="convert the JSONL log FILE to MCAP instead of summarising it")
    p.add_argument("-o", "--output", type=Path, metavar="FILE.mcap",
                   help="with --to-mcap: where to write (default: FILE with .mcap)")
    p.set_defaults(func=cmd_log)


def cmd_log(args: argparse.Namespace) -> int:
    """``homing log``."""
    if args.to_mcap:
        from companion.logs.convert import jsonl_to_mcap  # noqa: PLC0415

        if len(args.files) != 1:
            raise ConfigError("--to-mcap: give one JSONL file")
        src: Path = args.files[0]
        dst = args.output or src.with_suffix(".mcap")
        n = jsonl_to_mcap(src, dst)
        print(f"{src} -> {dst}: {n} messages")
        return 0
    from companion.logs.reader import read_flight  # noqa: PLC0415
    from companion.logs.summary import render, summarise  # noqa: PLC0415

    flight = read_flight(list(args.files))
    summary = summarise(flight)
    print(render(flight, summary))
    if args.json is not None:
        text = json.dumps(summary, indent=2) + "\n"
        if str(args.json) == "-":
            sys.stdout.write(text)
        else:
            args.json.write_text(text, encoding="utf-8")
    if args.plot is not None:
        from companion.logs.plot import plot_flight  # noqa: PLC0415

        plot_flight(flight, args.plot, args.files[0].name)
        print(f"plot: {args.plot}")
    return 0
