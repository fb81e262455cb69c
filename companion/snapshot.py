"""``homing snapshot --out MISSION.yaml``: record the home bearings at the home spot.

With the vehicle hovering (or standing) still at the spot it should come back
to, listen on the mission's ``zenoh.bearings_key`` (docs/interfaces.md) for
``--seconds``, average each landmark's bearings
(:func:`companion.core.snapshot.summarise_snapshot`: normalised mean, RMS
spread) and write ``landmarks`` and ``home.bearings`` (NED unit vectors) into
the mission file, keeping its other keys and their order.

The file is written only if the snapshot is accepted (every required landmark
seen in >= 50 % and >= 5 of the frames, every spread below the limit) and the
resulting mission passes :func:`companion.config.build_mission` (e.g. the home
must not break the FOV); then atomically (a temporary file in the same
directory, then ``os.replace``). The file goes through a PyYAML round trip:
keys, their order and values are kept, comments are not.

Exit status: 0 written; 1 refused (nothing written); 2 a bad flag or file, or
a Zenoh session that cannot open (found before listening).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol, TextIO

import yaml

from companion.config import MissionFile, ZenohConfig, build_mission
from companion.core.snapshot import SnapshotCriteria, SnapshotResult, summarise_snapshot
from companion.core.types import BearingFrame
from companion.errors import ConfigError
from companion.filedecode import decode_mapping, read_yaml
from companion.io.zenoh_bus import Received

EXIT_OK = 0
EXIT_REFUSED = 1
EXIT_BAD_INPUT = 2

DECIMALS = 6
"""Decimals of the bearing components written (1e-6 rad, far below camera noise)."""

ProgressFn = Callable[[float, int], None]
"""Called with (seconds left, frames so far) while listening."""


class BearingSource(Protocol):
    """What :func:`take_snapshot` needs of a bus (:class:`companion.io.zenoh_bus.ZenohBus`)."""

    def latest_bearings(self) -> Received[BearingFrame] | None: ...

    def wait_bearings(self, after_seq: int, timeout_s: float) -> Received[BearingFrame] | None: ...


def collect_frames(
    source: BearingSource,
    duration_s: float,
    clock: Callable[[], float] = time.monotonic,
    on_progress: ProgressFn | None = None,
    progress_period_s: float = 0.25,
) -> list[BearingFrame]:
    """Every frame ``source`` delivers during the next ``duration_s`` of ``clock``.

    A frame already held when the window opens is not counted (it may be stale).
    ``on_progress`` is called about every ``progress_period_s`` and once at the end.
    """
    start = clock()
    end = start + duration_s
    held = source.latest_bearings()
    seq = held.seq if held is not None else 0
    frames: list[BearingFrame] = []
    next_progress = start
    while (now := clock()) < end:
        if on_progress is not None and now >= next_progress:
            on_progress(end - now, len(frames))
            next_progress = now + progress_period_s
        got = source.wait_bearings(seq, min(end - now, progress_period_s))
        if got is not None and got.seq > seq:
            seq = got.seq
            frames.append(got.value)
    if on_progress is not None:
        on_progress(0.0, len(frames))
    return frames


def take_snapshot(
    source: BearingSource,
    landmark_ids: Sequence[str] | None,
    duration_s: float,
    clock: Callable[[], float] = time.monotonic,
    criteria: SnapshotCriteria | None = None,
    on_progress: ProgressFn | None = None,
) -> SnapshotResult:
    """Listen for ``duration_s`` (s of ``clock``) and summarise (see module docstring).

    ``landmark_ids`` None: every id seen is required.
    """
    frames = collect_frames(source, duration_s, clock, on_progress)
    return summarise_snapshot(frames, landmark_ids, criteria)


def base_mapping(out: Path, template: Path | None) -> tuple[dict[str, Any], MissionFile]:
    """The keys to keep (the template's, else those of ``out`` if it exists) and their
    decoded form (``home.bearings`` empty, ``landmarks`` as given or empty).

    Raises
    ------
    ConfigError
        Neither file to start from, a file that is not a YAML mapping, or a key
        other than ``landmarks`` / ``home.bearings`` that the mission would reject.
    """
    if template is not None:
        raw, source = read_yaml(template), str(template)
    elif out.exists():
        raw, source = read_yaml(out), str(out)
    else:
        raise ConfigError(f"{out}: does not exist; give --mission TEMPLATE.yaml to copy the other "
                          "keys (fov_deg, field, zenoh, ...) from")
    probe = dict(raw)
    probe.setdefault("landmarks", [])
    home = raw.get("home")
    probe["home"] = {**home, "bearings": {}} if isinstance(home, dict) else {"bearings": {}}
    # Every other key is checked now, before listening, not after.
    return raw, decode_mapping(probe, MissionFile, source)


def mission_with_home(raw: dict[str, Any], result: SnapshotResult) -> dict[str, Any]:
    """``raw`` with ``landmarks`` and ``home.bearings`` from ``result``; other keys and order kept.

    New keys go first, as in the shipped missions.
    """
    bearings = {lid: [round(float(c), DECIMALS) for c in b] for lid, b in result.bearings().items()}
    landmarks = list(result.landmark_ids)
    home_raw = raw.get("home")
    home = {**home_raw, "bearings": bearings} if isinstance(home_raw, dict) else {"bearings": bearings}
    head: dict[str, Any] = {}
    if "landmarks" not in raw:
        head["landmarks"] = landmarks
    if "home" not in raw:
        head["home"] = home
    out = {**head, **raw}
    out["landmarks"] = landmarks
    out["home"] = home
    return out


def write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and ``os.replace``.

    An existing file keeps its mode; a new one gets 0644 (mkstemp's would be 0600). A
    symbolic link is followed: its target is replaced, the link stays.
    """
    path = path.resolve()
    mode = path.stat().st_mode & 0o7777 if path.exists() else 0o644
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class _MissionDumper(yaml.SafeDumper):
    """Block mappings, flow lists of scalars: ``A: [0.28, -0.45, 0.85]`` as the shipped files."""


def _represent_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.Node:
    flat = all(not isinstance(v, dict | list) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flat)


_MissionDumper.add_representer(list, _represent_list)


def render_mission(raw: dict[str, Any], result: SnapshotResult, duration_s: float) -> str:
    """The YAML text: a one-line provenance comment, then the keys (leaf lists inline)."""
    worst = max((s.spread_rad for s in result.stats), default=0.0)
    stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    header = (f"# home.bearings from `homing snapshot` at {stamp}: {result.frames} frames over "
              f"{duration_s:g} s, worst spread {math.degrees(worst):.2f} deg RMS\n")
    body = yaml.dump(raw, Dumper=_MissionDumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True)
    return header + body


def save_snapshot(
    out: Path, raw: dict[str, Any], result: SnapshotResult, duration_s: float
) -> str | None:
    """Validate the mission with the snapshot's home and write it; the refusal reason or None.

    Nothing is written if ``result`` is refused or the mission would be invalid
    (the reason is then the :class:`ConfigError` line, e.g. the FOV).
    """
    if result.refusal is not None:
        return result.refusal
    new = mission_with_home(raw, result)
    try:
        build_mission(new, str(out))
    except ConfigError as exc:
        return f"the averaged bearings do not make a valid mission: {exc}"
    write_atomically(out, render_mission(new, result, duration_s))
    return None


def _split(values: list[str] | None) -> list[str] | None:
    if values is None:
        return None
    return [v.strip() for item in values for v in item.split(",") if v.strip()]


def zenoh_config(mf: MissionFile, args: argparse.Namespace) -> ZenohConfig:
    """The mission's ``zenoh`` section with the flags applied (flags are not written).

    ``--connect`` or ``--listen`` replaces both endpoint lists (an unset one is empty).
    """
    z = mf.zenoh
    connect, listen = _split(args.connect), _split(args.listen)
    if connect is not None or listen is not None:
        connect, listen = connect or [], listen or []
    else:
        connect, listen = list(z.connect), list(z.listen)
    if not connect and not listen:
        raise ConfigError("zenoh: no endpoint to connect to or listen on (--connect / --listen)")
    return ZenohConfig(mode=z.mode, connect=connect, listen=listen,
                       bearings_key=args.key or z.bearings_key, status_key=z.status_key)


def print_table(result: SnapshotResult, stream: TextIO) -> None:
    """id, frames seen, spread (deg RMS) and averaged bearing (NED) per landmark."""
    print(f"{'id':<12} {'frames':>9} {'spread_deg':>10}  bearing_ned", file=stream)
    for s in result.stats:
        spread = "-" if math.isnan(s.spread_rad) else f"{math.degrees(s.spread_rad):.3f}"
        bearing = "-" if s.frames_seen == 0 else "[" + ", ".join(f"{c:+.4f}" for c in s.bearing_ned) + "]"
        print(f"{s.landmark_id:<12} {f'{s.frames_seen}/{result.frames}':>9} {spread:>10}  {bearing}",
              file=stream)
    if result.ignored:
        print(f"ignored (not required): {', '.join(result.ignored)}", file=stream)


def _progress_printer(stream: TextIO) -> ProgressFn:
    live = stream.isatty()
    last = [math.inf]  # whole seconds left at the last line written

    def show(left_s: float, frames: int) -> None:
        line = f"listening: {left_s:4.1f} s left, {frames} frames"
        if live:
            stream.write("\r" + line + ("\n" if left_s <= 0.0 else ""))
            stream.flush()
        elif math.ceil(left_s) < last[0] or left_s <= 0.0:  # one line a second in a log
            last[0] = math.ceil(left_s)
            print(line, file=stream, flush=True)

    return show


def cmd_snapshot(args: argparse.Namespace) -> int:
    """``homing snapshot``: listen, average, write (see module docstring); the exit status.

    Raises
    ------
    ConfigError
        Bad flag, template or output file, or the Zenoh session fails to open (exit 2).
    """
    from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415  (zenoh only when listening)

    if not args.seconds > 0.0 or not math.isfinite(args.seconds):
        raise ConfigError(f"--seconds: must be a positive number, got {args.seconds:g}")
    if not 0.0 < args.max_spread_deg < 180.0:
        raise ConfigError(f"--max-spread-deg: must be in (0, 180), got {args.max_spread_deg:g}")
    out: Path = args.out
    if not out.parent.is_dir():
        raise ConfigError(f"--out: {out.parent} is not a directory")
    raw, mf = base_mapping(out, args.mission)
    ids = _split([args.landmarks]) if args.landmarks else (list(mf.landmarks) or None)
    config = zenoh_config(mf, args)
    criteria = SnapshotCriteria(max_spread_rad=math.radians(args.max_spread_deg))
    want = ", ".join(ids) if ids else "every id seen"
    print(f"snapshot: {args.seconds:g} s on {config.bearings_key} (connect {config.connect}, "
          f"listen {config.listen}); landmarks: {want}")
    try:
        bus = ZenohBus(config)
    except ConnectionError as exc:
        raise ConfigError(str(exc)) from None
    with bus:
        result = take_snapshot(bus, ids, args.seconds, criteria=criteria,
                               on_progress=_progress_printer(sys.stdout))
    print_table(result, sys.stdout)
    try:
        refusal = save_snapshot(out, raw, result, args.seconds)
    except OSError as exc:
        raise ConfigError(f"--out: cannot write {out}: {exc.strerror or exc}") from None
    if refusal is not None:
        print(f"homing snapshot: refused, {out} not written: {refusal}", file=sys.stderr)
        return EXIT_REFUSED
    print(f"wrote landmarks and home.bearings of {len(result.stats)} landmarks to {out}")
    return EXIT_OK


def configure_parser(p: argparse.ArgumentParser) -> None:
    """The ``snapshot`` options on ``p``."""
    p.add_argument("--out", type=Path, required=True, metavar="MISSION.yaml",
                   help="mission file to write landmarks and home.bearings into")
    p.add_argument("--mission", type=Path, metavar="TEMPLATE.yaml",
                   help="copy every other key from this mission (default: keep those of --out)")
    p.add_argument("--landmarks", metavar="A,B,C",
                   help="ids to require (default: the mission's landmarks, else every id seen)")
    p.add_argument("--seconds", type=float, default=5.0, help="listening time, s (default 5)")
    p.add_argument("--max-spread-deg", type=float, default=1.0,
                   help="refuse if a landmark's bearings spread more than this, deg RMS about "
                   "their mean (default 1.0)")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeat or "
                   "comma-separate; with --listen, replaces the mission's endpoints)")
    p.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help="Zenoh endpoint to listen on (as --connect)")
    p.add_argument("--key", help="bearings key (default: the mission's zenoh.bearings_key)")
    p.set_defaults(func=cmd_snapshot)


DESCRIPTION = (
    "With the vehicle still at the home spot, listen to the bearings topic for --seconds, check "
    "the bearings are steady and every landmark was seen, average them and write landmarks and "
    "home.bearings into --out, keeping its other keys and their order (a YAML round trip: "
    "comments are lost). Nothing is written if the snapshot is refused (exit 1) or the mission "
    "would be invalid. Endpoint flags are used for listening only, never written. Exit status: "
    "0 written, 1 refused (nothing written), 2 a bad flag or file (found before listening)."
)


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``snapshot`` on the ``homing`` sub-command parsers."""
    p = sub.add_parser("snapshot", help="average the bearings at home into a mission file",
                       description=DESCRIPTION)
    configure_parser(p)


def _main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry (``python -m companion.snapshot``), as ``homing snapshot``."""
    parser = argparse.ArgumentParser(prog="homing snapshot", description=DESCRIPTION)
    configure_parser(parser)
    args = parser.parse_args(argv)
    try:
        code: int = args.func(args)
    except ConfigError as exc:
        print(f"homing snapshot: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("homing snapshot: interrupted, nothing written", file=sys.stderr)
        return 130
    return code


if __name__ == "__main__":
    raise SystemExit(_main())
