"""``homing log --to-mcap FILE.jsonl``: a JSONL flight log rewritten as MCAP.

The JSONL records go through the same sink the companion flies with
(:class:`companion.logs.mcap_sink.McapSink`), at their own times, so the MCAP is what
``--log FILE.mcap`` would have written (a log from before the header line has no home
bearings, cone or FOV: those channels stay empty).
"""

from __future__ import annotations

from pathlib import Path

from companion.errors import ConfigError
from companion.logs.reader import iter_jsonl
from companion.logs.sink import log_format


def jsonl_to_mcap(src: Path, dst: Path) -> int:
    """Convert; the number of MCAP messages written. ConfigError on a bad file."""
    from companion.logs.mcap_sink import McapSink  # noqa: PLC0415

    if log_format(src, "--to-mcap") != "jsonl":
        raise ConfigError(f"--to-mcap {src}: expected a .jsonl log")
    if log_format(dst, "-o") != "mcap":
        raise ConfigError(f"-o {dst}: expected a .mcap file")
    if not src.is_file():
        raise ConfigError(f"{src}: no such file")
    sink = McapSink(dst)
    try:
        for r in iter_jsonl(src):
            kind = r.pop("kind", None)
            if kind == "header" or (kind == "event" and r.get("event") == "header"):
                sink.header({k: v for k, v in r.items() if k not in ("event", "t")})
            elif kind == "tick":
                sink.tick(r)
            elif kind == "event":
                sink.event(str(r.pop("event", "")), **r)
    finally:
        sink.close()
    if sink.failed:
        raise ConfigError(f"{dst}: cannot write: {sink.failed}")
    return sink.messages
