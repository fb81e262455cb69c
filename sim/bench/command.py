"""``homing bench BENCH.yaml``: worlds x seeded starts x conditions x controllers, in lockstep.

Bench file (unknown keys are errors; paths relative to the bench file)::

    worlds: [../worlds/default.yaml, ../worlds/six.yaml]   # world files
    starts: 100              # seeded random starts per world (sim.lockstep.scenarios.random_starts)
    start_seed: 0            # seed of the starts
    min_dist_m: 5.0          # start distance from home, m
    max_dist_m: 15.0
    margin_deg: 5.0          # every landmark this far inside the camera cone at the start
    noise_deg: [0, 0.5, 2]   # camera noise conditions, 1 sigma per axis, deg
    dropout: [0, 0.1]        # camera dropout conditions, probability per landmark and frame
    controllers: [paper, robust, paper+mean, paper+linear, alv, tron]
    seed: 0                  # base of the episodes' noise seeds
    max_time_s: null         # override every world's max_time_s
    bearing_filter: tracker  # tracker | hold
    tracker_engine: mission  # mission (the worlds' tracker.engine) | filterpy | stacked
    vehicle_errors: [true]   # the worlds' autopilot errors on (true), off (false), or both
    error_profile: null      # a named autopilot error profile (sim.lockstep.error_profiles:
                             # ardupilot, px4) replacing every world's vehicle errors; null: the
                             # worlds' own (the shipped worlds: ArduCopter-like)
    mission: null            # a mission file every world flies instead of its own (its
                             # landmarks, home bearings and fov_deg from the world's truth);
                             # null: each world's mission
    random_worlds: 0         # add this many seeded random worlds (sim.lockstep.scenarios.random_world)
    random_world_seed: 0     # ... with seeds random_world_seed, random_world_seed + 1, ...
    edge_deg: null           # [lo, hi]: starts whose worst landmark is lo-hi deg inside the cone's
                             # edge (sim.lockstep.scenarios.edge_starts) instead of margin_deg inside
    start_speed_m_s: [0, 0]  # [lo, hi]: each start's speed, uniform (seeded per world)
    start_directions: [widening]  # widening (toward the FOV obstacle set) and/or random: each
                             # start position is flown once per direction
    recoverability: false    # label each start recoverable or not (sim.lockstep.recoverability)
    recoverable_margin_deg: 0.5  # ... recoverable: a witness history clears the cone's edge by this
    recoverability_aim: mean # ... with the witness's camera aimed at the mean bearing or the centre
                             # of the smallest enclosing cone (enclosing: companion.core.aim)
    recoverability_camera: truth  # truth: the witness's camera aimed on the truth bearings;
                             # tracked: a start recoverable on the truth is recoverable in a
                             # condition only if its witness, flown through the companion's own
                             # camera, tracker and gimbal rule (that condition's noise, dropout
                             # and seed), keeps every landmark in view (per episode)

Every controller of a (world, start, condition) gets the same noise seed
(common random numbers, so controllers are compared on the same draws). Peer
laws (:mod:`sim.bench.peers`) are skipped on unicycle worlds, which the field
drives through eq. (unicycle). Episodes run with
:func:`sim.bench.batch.run_many` on all cores, with the batched engine by default
(``--engine scalar``: the reference, one episode at a time; both give the same
metrics), or on a Dask cluster with ``--cluster ADDRESS`` (:mod:`sim.bench.cluster`;
``local`` starts one on this machine); the table (:mod:`sim.bench.table`)
goes to stdout, a one-line progress bar to stderr, ``--json OUT`` the rows
(and with ``--per-episode`` every episode's case and metrics).

A long bench runs in parts: ``--first-start K`` flies starts K to N - 1 of each
world with the seeds of the whole run, and ``homing bench --merge A.json B.json
[--json OUT]`` makes one table of parts written with ``--per-episode``
(refusing parts of different benches or the same episode twice). A ``--json``
name ending in ``.gz`` is written and read gzip-compressed.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
import platform
import resource
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import msgspec
import numpy as np

from companion.errors import ConfigError
from companion.filedecode import decode_mapping, fail, read_yaml
from sim.bench.batch import BATCH_SIZE, ENGINES, Engine, run_many
from sim.bench.merge import cmd_merge, write_json
from sim.bench.peers import CONTROLLERS, applies_to, law_factory
from sim.bench.table import EpisodeCase, format_table, summarise
from sim.lockstep.engine import EpisodeSpec
from sim.lockstep.scenarios import edge_starts, random_starts, random_world, start_velocity
from sim.lockstep.world import World, load_world

if TYPE_CHECKING:
    from sim.lockstep.recoverability import Recovery

NonNegative = Annotated[float, msgspec.Meta(ge=0)]
Positive = Annotated[float, msgspec.Meta(gt=0)]
Probability = Annotated[float, msgspec.Meta(ge=0, le=1)]


class BenchFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The bench file exactly as written (module docstring)."""

    worlds: list[str]
    controllers: list[str]
    starts: Annotated[int, msgspec.Meta(ge=1)] = 100
    start_seed: int = 0
    min_dist_m: Positive = 5.0
    max_dist_m: Positive = 15.0
    margin_deg: NonNegative = 5.0
    noise_deg: list[NonNegative] = msgspec.field(default_factory=lambda: [0.0])
    dropout: list[Probability] = msgspec.field(default_factory=lambda: [0.0])
    seed: int = 0
    max_time_s: Positive | None = None
    bearing_filter: Literal["tracker", "hold"] = "tracker"
    tracker_engine: Literal["mission", "filterpy", "stacked"] = "mission"
    # The worlds' autopilot errors (velocity bias, accel scale and offset) on, off, or both.
    vehicle_errors: list[bool] = msgspec.field(default_factory=lambda: [True])
    # Another autopilot's flavour of the same worlds (module docstring).
    error_profile: str | None = None
    mission: str | None = None
    # Issue 13's harsh starts (module docstring).
    random_worlds: Annotated[int, msgspec.Meta(ge=0)] = 0
    random_world_seed: int = 0
    edge_deg: list[NonNegative] | None = None
    start_speed_m_s: list[NonNegative] = msgspec.field(default_factory=lambda: [0.0, 0.0])
    start_directions: list[Literal["widening", "random"]] = msgspec.field(
        default_factory=lambda: ["widening"])
    recoverability: bool = False
    recoverable_margin_deg: NonNegative = 0.5
    recoverability_aim: Literal["mean", "enclosing"] = "mean"
    recoverability_camera: Literal["truth", "tracked"] = "truth"


@dataclass(frozen=True)
class Bench:
    """A validated bench: the file, its worlds and their seeded starts.

    Attributes
    ----------
    file : BenchFile
        Keys as given, defaults filled in.
    source : str
        The bench file's name.
    worlds : tuple[World, ...]
        Loaded worlds, file order.
    starts : tuple[tuple[np.ndarray, ...], ...]
        Per world, the admissible random starts this run flies, NED m: starts
        ``first_start`` to ``file.starts - 1`` of the world's seeded list (with several
        ``start_directions``, each position once per direction, in that order).
    first_start : int
        Index of the first of them (a run split in parts: ``--first-start``).
    velocities : tuple[tuple[np.ndarray | None, ...], ...]
        Per world and start, its start velocity (None: the world's, at rest).
    """

    file: BenchFile
    source: str
    worlds: tuple[World, ...]
    starts: tuple[tuple[np.ndarray, ...], ...]
    first_start: int = 0
    velocities: tuple[tuple[np.ndarray | None, ...], ...] = ()

    def _velocities(self) -> tuple[tuple[np.ndarray | None, ...], ...]:
        return self.velocities or tuple((None,) * len(s) for s in self.starts)

    def recoveries(self, processes: int | None = None) -> dict[tuple[int, int], Recovery]:
        """The verdict on each start (world index, start index)
        (:func:`sim.lockstep.recoverability.recovery`, on ``processes`` workers)."""
        from sim.lockstep.recoverability import recovery_many  # noqa: PLC0415

        jobs = []
        keys = []
        for w_idx, s_idx, world, start, v in self._start_list():
            jobs.append((world, start, v, world.mission.control.max_accel, s_idx,
                         self.file.recoverability_aim))
            keys.append((w_idx, s_idx))
        verdicts = recovery_many(jobs, processes)
        return dict(zip(keys, verdicts, strict=True))

    def recoverability(self, processes: int | None = None) -> dict[tuple[int, int], float]:
        """The best witness margin of each start (world index, start index), degrees
        (:meth:`recoveries`)."""
        return {key: r.margin_deg for key, r in self.recoveries(processes).items()}

    def tracked_labels(self, verdicts: dict[tuple[int, int], Recovery],
                       processes: int | None = None) -> dict[tuple[int, int, int, int], bool]:
        """Per (world, start, noise, dropout) index: whether the start's witness, flown
        through the companion's camera, tracker and gimbal rule with that condition's noise,
        dropout and seed (:func:`sim.lockstep.recoverability.replay_frames_out`), keeps every
        landmark in view; False where the truth label already says unrecoverable."""
        from sim.lockstep.recoverability import replay_many  # noqa: PLC0415

        f = self.file
        out: dict[tuple[int, int, int, int], bool] = {}
        jobs = []
        keys = []
        for w_idx, s_idx, world, start, v in self._start_list():
            verdict = verdicts[(w_idx, s_idx)]
            for n_idx, noise in enumerate(f.noise_deg):
                for d_idx, dropout in enumerate(f.dropout):
                    key = (w_idx, s_idx, n_idx, d_idx)
                    if verdict.margin_deg < f.recoverable_margin_deg:
                        out[key] = False
                        continue
                    jobs.append((world, start, v, verdict, world.mission.control.max_accel,
                                 f.recoverability_aim, noise, dropout,
                                 self.seed(w_idx, s_idx, n_idx, d_idx), f.tracker_engine))
                    keys.append(key)
        for key, frames_out in zip(keys, replay_many(jobs, processes), strict=True):
            out[key] = frames_out == 0
        return out

    def _start_list(self) -> list[tuple[int, int, World, np.ndarray, np.ndarray]]:
        """(world index, start index, world, start, start velocity) of every start flown."""
        out = []
        for w_idx, (world, starts, vels) in enumerate(zip(self.worlds, self.starts,
                                                          self._velocities(), strict=True)):
            for s_idx, (start, v0) in enumerate(zip(starts, vels, strict=True),
                                                start=self.first_start):
                out.append((w_idx, s_idx, world, start,
                            np.zeros(world.dim) if v0 is None else v0))
        return out

    def seed(self, w_idx: int, s_idx: int, n_idx: int, d_idx: int) -> int:
        """The noise seed of a (world, start, noise, dropout): every controller's."""
        return int(np.random.SeedSequence(
            [self.file.seed, w_idx, s_idx, n_idx, d_idx]).generate_state(1)[0])

    def cases(self, recoverable: dict[tuple[int, int], float] | None = None,
              tracked: dict[tuple[int, int, int, int], bool] | None = None,
              ) -> list[tuple[EpisodeSpec, EpisodeCase]]:
        """Every episode with what it varies, in order world, start, condition, controller;
        ``recoverable`` (:meth:`recoverability`'s margins) labels the cases: recoverable
        where the margin is at least ``recoverable_margin_deg``; ``tracked``
        (:meth:`tracked_labels`) replaces that label per condition (the truth one is kept
        in ``recoverable_truth``)."""
        f = self.file
        out = []
        for w_idx, (world, starts, vels) in enumerate(zip(self.worlds, self.starts,
                                                          self._velocities(), strict=True)):
            ctl = world.mission.control
            for s_idx, (start, v0) in enumerate(zip(starts, vels, strict=True),
                                                start=self.first_start):
                margin = None if recoverable is None else recoverable[(w_idx, s_idx)]
                truth = None if margin is None else margin >= f.recoverable_margin_deg
                for n_idx, noise in enumerate(f.noise_deg):
                    for d_idx, dropout in enumerate(f.dropout):
                        seed = self.seed(w_idx, s_idx, n_idx, d_idx)
                        saved = truth if tracked is None else tracked[(w_idx, s_idx, n_idx,
                                                                       d_idx)]
                        for errors, name in itertools.product(f.vehicle_errors,
                                                              f.controllers):
                            if not applies_to(name, world.vehicle.model):
                                continue
                            spec = EpisodeSpec(
                                world=world, seed=seed, start_m=start, start_velocity_m_s=v0,
                                noise_deg=noise,
                                dropout=dropout, law=law_factory(name),
                                bearing_filter=f.bearing_filter, max_time_s=f.max_time_s,
                                tracker_engine=f.tracker_engine, perfect_vehicle=not errors,
                            )
                            case = EpisodeCase(
                                world=world.source, start_index=s_idx, controller=name,
                                noise_deg=noise, dropout=dropout, seed=seed,
                                max_accel_m_s2=ctl.max_accel, max_speed_m_s=ctl.max_speed,
                                vehicle_errors=errors, recoverable=saved,
                                recovery_margin_deg=(None if margin is None
                                                     else round(margin, 3)),
                                recoverable_truth=truth if tracked is not None else None,
                            )
                            out.append((spec, case))
        return out

    def episodes(self) -> list[EpisodeSpec]:
        """Every episode spec (see :meth:`cases`)."""
        return [spec for spec, _ in self.cases()]


def build_bench(raw: dict[str, Any], source: str, base_dir: Path,
                starts_override: int | None = None, first_start: int = 0) -> Bench:
    """Validate a raw mapping into a :class:`Bench`; ``starts_override`` replaces ``starts``.

    With ``first_start`` K the bench flies starts K to N - 1 only (N the starts per
    world), with the seeds the whole run gives them: parts run apart and merged
    (``homing bench --merge``) are the whole run.

    Raises
    ------
    ConfigError
        One line naming the file, the key and the reason.
    """
    bf = decode_mapping(raw, BenchFile, source)
    if not bf.worlds:
        fail(source, "worlds", "at least one world file is needed")
    if not bf.controllers:
        fail(source, "controllers", "at least one controller is needed")
    for n, name in enumerate(bf.controllers):
        if name not in CONTROLLERS:
            fail(source, f"controllers[{n}]", f"unknown controller {name!r} (known: "
                 f"{', '.join(CONTROLLERS)})")
    if len(set(bf.controllers)) != len(bf.controllers):
        fail(source, "controllers", "a controller is listed twice")
    for key in ("noise_deg", "dropout"):
        if not getattr(bf, key):
            fail(source, key, "at least one value is needed")
    if bf.min_dist_m >= bf.max_dist_m:
        fail(source, "max_dist_m", f"must be above min_dist_m ({bf.min_dist_m:g})")
    n_starts = bf.starts if starts_override is None else starts_override
    directions = list(dict.fromkeys(bf.start_directions))
    if not directions:
        fail(source, "start_directions", "at least one direction is needed")
    n_flown = n_starts * len(directions)
    if not 0 <= first_start < n_flown:
        fail(source, "starts", f"first start {first_start} is not below the {n_flown} starts "
             "per world")
    for key in ("edge_deg", "start_speed_m_s"):
        pair = getattr(bf, key)
        if pair is not None and (len(pair) != 2 or pair[0] > pair[1]):
            fail(source, key, f"expected [lo, hi] with lo <= hi, got {pair}")
    worlds = []
    all_starts = []
    all_velocities = []
    loaded = _load_worlds(bf, source, base_dir)
    moving = bf.start_speed_m_s[1] > 0.0
    for n, (where, world) in enumerate(loaded):
        try:
            if bf.edge_deg is None:
                positions = random_starts(world, n_starts, bf.start_seed + n, bf.min_dist_m,
                                          bf.max_dist_m, bf.margin_deg)
            else:
                positions = edge_starts(world, n_starts, bf.start_seed + n, bf.min_dist_m,
                                        bf.max_dist_m, (bf.edge_deg[0], bf.edge_deg[1]))
        except RuntimeError as exc:
            fail(source, where, f"{exc} (start distance or margin too tight)")
        rng = np.random.default_rng([bf.start_seed + n, 13])
        starts: list[np.ndarray] = []
        velocities: list[np.ndarray | None] = []
        for position in positions:
            for direction in directions:
                starts.append(position)
                lo, hi = bf.start_speed_m_s
                speed = float(rng.uniform(lo, hi)) if moving else 0.0
                velocities.append(start_velocity(world, position, speed, direction, rng)
                                  if moving else None)
        worlds.append(world)
        all_starts.append(tuple(starts[first_start:]))
        all_velocities.append(tuple(velocities[first_start:]))
    return Bench(file=bf, source=source, worlds=tuple(worlds), starts=tuple(all_starts),
                 first_start=first_start, velocities=tuple(all_velocities))


def _load_worlds(bf: BenchFile, source: str, base_dir: Path) -> list[tuple[str, World]]:
    """The bench's worlds (files, then random ones), each with the bench's ``mission`` and
    ``error_profile`` where given, and where each came from (for error messages)."""
    from sim.lockstep.error_profiles import ERROR_PROFILES, with_error_profile  # noqa: PLC0415

    if bf.error_profile is not None and bf.error_profile not in ERROR_PROFILES:
        fail(source, "error_profile", f"unknown error profile {bf.error_profile!r} (known: "
             f"{', '.join(ERROR_PROFILES)})")
    overrides: dict[str, Any] = {}
    mission_path: Path | None = None
    if bf.mission is not None:
        try:
            mission_path = (base_dir / bf.mission).resolve()
            found = mission_path.is_file()
        except (ValueError, OSError) as exc:  # a NUL byte, a loop of links, a name too long
            fail(source, "mission", f"not a usable path: {exc}")
        if not found:
            fail(source, "mission", f"no such file: {mission_path}")
        overrides["mission"] = str(mission_path)
    loaded: list[tuple[str, World]] = []
    for n, name in enumerate(bf.worlds):
        try:
            path = (base_dir / name).resolve()
        except (ValueError, OSError) as exc:  # a NUL byte, a loop of links
            fail(source, f"worlds[{n}]", f"not a usable path: {exc}")
        try:
            loaded.append((f"worlds[{n}]", load_world(path, overrides)))
        except ConfigError as exc:
            fail(source, f"worlds[{n}]", str(exc))
    for n in range(bf.random_worlds):
        where = f"random_worlds ({n})"
        try:
            loaded.append((where, random_world(bf.random_world_seed + n) if mission_path is None
                           else random_world(bf.random_world_seed + n, mission=mission_path)))
        except ConfigError as exc:
            fail(source, where, str(exc))
    if bf.error_profile is not None:
        loaded = [(where, with_error_profile(w, bf.error_profile)) for where, w in loaded]
    return loaded


def load_bench(path: str | Path, starts_override: int | None = None,
               first_start: int = 0) -> Bench:
    """Load and validate a bench file (docs/interfaces.md, ``homing bench``)."""
    from companion.filekind import expect_kind  # noqa: PLC0415
    from companion.resources import resolve_config  # noqa: PLC0415

    p = resolve_config(Path(path))
    raw = read_yaml(p)
    expect_kind(raw, p, "bench", "bench")
    return build_bench(raw, str(p), p.resolve().parent, starts_override, first_start)


class ProgressLine:
    """A single updating progress line on a stream (stderr): done/total, rate, ETA."""

    def __init__(self, stream: Any = None, label: str = "bench", min_interval_s: float = 0.5) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        self.min_interval_s = min_interval_s
        self._t0 = time.perf_counter()
        self._last = -1.0e9

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if done < total and now - self._last < self.min_interval_s:
            return
        self._last = now
        elapsed = now - self._t0
        eta = elapsed / done * (total - done) if done else 0.0
        width = 30
        filled = int(width * done / total) if total else width
        bar = "#" * filled + "." * (width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {done}/{total} episodes, {elapsed:.0f} s, "
                          f"ETA {eta:.0f} s ")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


def machine() -> dict[str, Any]:
    """Where the bench ran (for the results' provenance)."""
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(), "python": platform.python_version()}


def run_bench(bench: Bench, processes: int | None = None, progress: bool = True,
              engine: Engine = "batched", cluster: str | None = None,
              batch_size: int = BATCH_SIZE) -> dict[str, Any]:
    """Run every episode; the rows, the episodes and the run's provenance.

    ``cluster``: a Dask scheduler address, or ``local`` (:mod:`sim.bench.cluster`);
    None: worker processes on this machine.
    """
    t0 = time.perf_counter()
    cpu0 = _cpu_s()
    recoverable = None
    tracked = None
    if bench.file.recoverability:
        verdicts = bench.recoveries(processes or os.cpu_count() or 1)
        recoverable = {key: r.margin_deg for key, r in verdicts.items()}
        if bench.file.recoverability_camera == "tracked":
            tracked = bench.tracked_labels(verdicts, processes or os.cpu_count() or 1)
    recoverability_s = time.perf_counter() - t0
    pairs = bench.cases(recoverable, tracked)
    specs = [spec for spec, _ in pairs]
    cases = [case for _, case in pairs]
    n = processes or os.cpu_count() or 1
    line = ProgressLine() if progress else None
    if cluster is None:
        metrics = run_many(specs, processes=n, progress=line, engine=engine,
                           batch_size=batch_size)
    else:
        from sim.bench.cluster import run_on_cluster  # noqa: PLC0415 (imports dask)

        metrics, n = run_on_cluster(specs, cluster, workers=processes, progress=line,
                                    engine=engine, batch_size=batch_size,
                                    log=sys.stderr if progress else None)
    wall = time.perf_counter() - t0
    cpu = _cpu_s() - cpu0
    rows = summarise(cases, metrics, bench.file.controllers)
    return {
        "bench": bench.source,
        "error_profile": bench.file.error_profile,
        "mission": bench.file.mission,
        "starts": [bench.first_start, bench.first_start + len(bench.starts[0])],
        "episodes": len(specs),
        "engine": engine,
        "cluster": cluster,
        "processes": n,
        "wall_s": round(wall, 1),
        "recoverability_wall_s": round(recoverability_s, 1) if recoverable is not None else None,
        # CPU seconds of this process and its worker processes (None on a cluster): the
        # cost in core-seconds, whatever else shared the machine.
        "cpu_s": round(cpu, 1) if cluster is None else None,
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "sim_s": round(sum(float(m["sim_time_s"]) for m in metrics), 1),
        "machine": machine(),
        "rows": rows,
        "per_episode": [{**asdict(c), **m} for c, m in zip(cases, metrics, strict=True)],
    }


def _cpu_s() -> float:
    """CPU seconds (user + system) of this process and of its children that have ended."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def cmd_bench(args: argparse.Namespace) -> int:
    """``homing bench BENCH``: run, print the table, optionally write JSON."""
    if args.merge:
        return cmd_merge(args)
    bench = load_bench(args.bench, args.starts, args.first_start)
    if args.max_time is not None:
        bench = dataclasses.replace(
            bench, file=msgspec.structs.replace(bench.file, max_time_s=args.max_time))
    if args.cluster is None:
        result = run_bench(bench, args.processes, progress=not args.quiet, engine=args.engine,
                           batch_size=args.batch_size)
    else:
        from sim.bench.cluster import ClusterError  # noqa: PLC0415 (imports dask)

        try:
            result = run_bench(bench, args.processes, progress=not args.quiet,
                               engine=args.engine, cluster=args.cluster,
                               batch_size=args.batch_size)
        except ClusterError as exc:
            print(f"homing bench: --cluster {args.cluster}: {exc}", file=sys.stderr)
            return 2
    where = f"cluster {args.cluster}, {result['processes']} workers" if args.cluster else \
        f"{result['processes']} processes"
    print(f"# {bench.source}: {result['episodes']} episodes, {args.engine} engine, {where}, "
          f"starts {result['starts'][0]}-{result['starts'][1] - 1} of each world, "
          f"wall {result['wall_s']} s, simulated {result['sim_s']} s "
          f"({result['sim_s'] / max(result['wall_s'], 1e-9):.0f}x real time overall)")
    if result["cpu_s"]:
        print(f"# CPU {result['cpu_s']} s ({result['sim_s'] / result['cpu_s']:.0f}x real time per "
              f"core-second); load average at the end "
              f"{', '.join(str(x) for x in result['load_average'])}")
    if bench.file.error_profile is not None or bench.file.mission is not None:
        errors = (f"the {bench.file.error_profile} error profile" if bench.file.error_profile
                  else "its own autopilot errors")
        print(f"# every world with {errors}, flying {bench.file.mission or 'its own mission'}")
    if any(w.vehicle.model == "unicycle" for w in bench.worlds):
        print("# peers (alv, tron) skip unicycle worlds")
    print(format_table(result["rows"]))
    return write_json(args, result)


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``homing bench`` on the CLI's sub-command parsers."""
    p = sub.add_parser("bench", help="many lockstep episodes on all cores; a table and --json",
                       description="Run every world x seeded start x noise x dropout x "
                       "controller of BENCH in lockstep on all cores; print one row per "
                       "controller and condition.")
    p.add_argument("bench", type=Path, help="bench YAML file (with --merge: the first JSON)")
    p.add_argument("merge_more", type=Path, nargs="*", metavar="MORE",
                   help="with --merge: the other parts' JSON files")
    p.add_argument("--json", type=Path, metavar="OUT", help="write the rows as JSON ('-': stdout)")
    p.add_argument("--per-episode", action="store_true",
                   help="with --json, also write every episode's case and metrics")
    p.add_argument("--processes", type=_positive_int, default=None, metavar="N",
                   help="worker processes (default: all cores)")
    p.add_argument("--starts", type=_positive_int, default=None, metavar="N",
                   help="use N starts per world instead of the file's (a smaller run)")
    p.add_argument("--first-start", type=_non_negative_int, default=0, metavar="K",
                   help="fly starts K to N-1 only, with the seeds the whole run gives them "
                   "(a run in parts; merge the parts' --per-episode JSON with --merge)")
    p.add_argument("--merge", action="store_true",
                   help="instead of running: merge the --per-episode JSON files given as BENCH "
                   "and MORE (parts of one bench) into one table (and --json)")
    p.add_argument("--max-time", type=_positive_float, default=None, metavar="S",
                   help="override every episode's max_time_s")
    p.add_argument("--engine", choices=ENGINES, default="batched",
                   help="batched (default: episodes advance together, many per numpy call) or "
                   "scalar (the reference, one episode at a time); the same metrics")
    p.add_argument("--batch-size", type=_positive_int, default=BATCH_SIZE, metavar="N",
                   help=f"episodes per batch, one task each (default {BATCH_SIZE})")
    p.add_argument("--cluster", default=None, metavar="ADDRESS",
                   help="run the tasks on a Dask cluster: a scheduler address "
                   "(tcp://HOST:8786), or 'local' to start one on this machine (127.0.0.1, "
                   "--processes workers, no dashboard); needs 'pip install homing[cluster]'")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(func=cmd_bench)


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value
