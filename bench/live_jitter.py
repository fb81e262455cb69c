"""Benchmark: the companion's tick jitter with two live viewers attached against none (issue 23).

Run: ``.venv/bin/python bench/live_jitter.py [--runs N] [--seconds S] [--warmup S]``.
Prints a table and the machine, saves ``bench/results/live_jitter.json``. Nothing is asserted.

Each case starts a real ``homing fly MISSION --quiet --foxglove 127.0.0.1:P`` (50 Hz control,
30 Hz camera, k = 4 landmarks; the peers of bench/latency.py: a UDP autopilot and a Zenoh camera
in this process, everything on 127.0.0.1) and, in the "2 viewers" case, two
@foxglove/ws-protocol clients (Node.js, tests/integration/js/ws-client/subscribe.js, installed
as the test installs it) subscribed to every channel for the whole window; with ``--stuck`` a
third case adds, beside those two, a client that subscribes to every channel with a 4 kB
receive buffer and never reads (tests/unit/logs/ws_raw.py). Over the window
(after HOMING and a warm-up) it samples the companion's status every 0.5 s: ``loop_jitter_ms``
(p99 lateness of the periodic ticks over the last 500, about 10 s at 50 Hz with 30 Hz frames),
``overruns``; and the process's CPU (utime + stime over the window, % of one core). Cases
alternate (none, two, none, two, ...) so that both see the same background load.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from latency import REPO, RESULTS, machine, stop_process
from latency_peers import Autopilot, Camera, StatusWatch, free_port, proc_cpu_s, write_mission

sys.path.insert(0, str(REPO))
from companion.config import ZenohConfig
from companion.io.zenoh_bus import ZenohBus
from companion.logs.channels import TOPICS
from tests.integration.ws_client import (
    installed_client,
    result,
    start_subscriber,
    wait_listening,
)
from tests.unit.logs.ws_raw import RawClient

K, CONTROL_HZ, CAMERA_HZ = 4, 50.0, 30.0


def run_case(viewers: int, seconds: float, warmup_s: float, workdir: Path,
             client: Path, stuck: bool = False) -> dict[str, Any]:
    udp_port, tcp_port, ws_port = (free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM),
                                   free_port(socket.SOCK_STREAM))
    mission = workdir / f"mission_{viewers}.yaml"
    scene = write_mission(mission, K, CONTROL_HZ, udp_port, tcp_port)
    err = (workdir / f"fly_{viewers}.stderr").open("wb")
    proc = subprocess.Popen([sys.executable, "-m", "companion.cli", "fly", str(mission), "--quiet",
                             "--foxglove", f"127.0.0.1:{ws_port}"], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=err)
    out: dict[str, Any] = {"viewers": viewers, "stuck": stuck}
    stuck_client: RawClient | None = None
    autopilot = Autopilot(udp_port)
    bus = ZenohBus(ZenohConfig(mode="peer", connect=[f"tcp/127.0.0.1:{tcp_port}"], listen=[]),
                   subscribe_bearings=False)
    subs: list[subprocess.Popen[str]] = []
    try:
        status = StatusWatch(bus)
        camera = Camera(bus, scene["ids"], scene["bearings"], CAMERA_HZ)
        polling = threading.Event()

        def poll() -> None:  # the status subscriber is read by polling (it sets .homing)
            while not polling.wait(0.05):
                status.latest()

        poller = threading.Thread(target=poll, daemon=True)
        poller.start()
        camera.run_until(time.perf_counter() + 30.0, keep=False, until=status.homing)
        if not status.homing.is_set() or not wait_listening(ws_port, 10):
            out["error"] = "never reached HOMING or no server"
            polling.set()
            return out
        subs = [start_subscriber(client, ws_port, warmup_s + seconds + 5, 0)
                for _ in range(viewers)]
        if stuck:  # subscribes to everything with a 4 kB receive buffer, and never reads
            stuck_client = RawClient(ws_port, rcvbuf=4096)
            stuck_client.subscribe_all(len(TOPICS))
        camera.run_until(time.perf_counter() + warmup_s, keep=False)
        samples: list[float] = []
        stop = threading.Event()

        def sample() -> None:
            while not stop.wait(0.5):
                s = status.latest()
                if s is not None:
                    samples.append(float(s.extra.get("loop_jitter_ms", float("nan"))))

        th = threading.Thread(target=sample, daemon=True)
        th.start()
        last0 = status.latest()
        cpu0, wall0 = proc_cpu_s(proc.pid), time.perf_counter()
        camera.run_until(wall0 + seconds, keep=False)
        cpu1, wall1 = proc_cpu_s(proc.pid), time.perf_counter()
        stop.set()
        th.join(2)
        polling.set()
        poller.join(2)
        last = status.latest()
        out["cpu_pct"] = round(100.0 * (cpu1 - cpu0) / (wall1 - wall0), 2)
        out["jitter_p99_ms_samples"] = samples
        out["jitter_p99_ms_max"] = round(max(samples), 3) if samples else None
        out["jitter_p99_ms_median"] = round(sorted(samples)[len(samples) // 2], 3) if samples else None
        out["overruns_in_window"] = (int(last.extra.get("overruns", 0)) -
                                     int(last0.extra.get("overruns", 0))) if last and last0 else None
        out["state"] = last.state if last else None
    finally:
        counts = []
        for p in subs:
            p.terminate()
            try:
                rep = result(p, 10)
                counts.append(sum(c["n"] for c in rep["channels"].values()))
            except Exception as exc:  # a viewer that failed: say so, do not hide it
                counts.append(f"failed: {exc}")
        out["messages_per_viewer"] = counts
        if stuck_client is not None:
            stuck_client.close()
        out["exit_code"] = stop_process(proc)
        bus.close()
        autopilot.close()
        err.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--warmup", type=float, default=3.0)
    ap.add_argument("--stuck", action="store_true",
                    help="a third case per run: two viewers and one that never reads")
    args = ap.parse_args()
    client = installed_client()
    cases = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.runs):
            for viewers, stuck in ((0, False), (2, False), *(((2, True),) if args.stuck else ())):
                c = run_case(viewers, args.seconds, args.warmup, Path(tmp), client, stuck)
                print(json.dumps({k: v for k, v in c.items() if k != "jitter_p99_ms_samples"}),
                      flush=True)
                cases.append(c)
    info = machine()
    print(f"machine: {info}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    head = f"{'viewers':>9} {'CPU % core':>10} {'jitter p99 ms (median/max of samples)':>38} " \
           f"{'overruns':>8}  messages per viewer"
    print(head)
    for c in cases:
        who = f"{c['viewers']}{'+stuck' if c['stuck'] else ''}"
        print(f"{who:>9} {c.get('cpu_pct', '-'):>10} "
              f"{str(c.get('jitter_p99_ms_median')) + ' / ' + str(c.get('jitter_p99_ms_max')):>38} "
              f"{c.get('overruns_in_window', '-')!s:>8}  {c.get('messages_per_viewer')}")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "live_jitter.json").write_text(json.dumps(
        {"machine": info, "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
         "loadavg_before_after": os.getloadavg(), "cases": cases}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
