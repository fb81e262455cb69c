"""Which mapping grows in a bare Zenoh subscriber when a same-host peer sends bigger messages.

No homing code: a subscriber process (a RingChannel of 1 and a reader thread, as
companion/io/zenoh_bus.py) listens on tcp/127.0.0.1; this process connects as a publisher
with Zenoh's default configuration and sends 3 messages of each size in turn. After each
size the subscriber prints its RSS, threads, descriptors and the mappings whose resident
size grew most (/proc/self/smaps).

    python bench/zenoh_rss_probe.py [--sizes 100,3000,5000,70000,200000]
        [--set transport/shared_memory/enabled=false] [--set KEY=JSON ...]

``--set`` applies to the subscriber only (the publisher keeps Zenoh's defaults, as a
third-party camera pipeline would). The environment (e.g. MALLOC_ARENA_MAX) is passed on.
Results: docs/results.md, "2026-12-24: the soak's RSS step".
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import threading
import time

import zenoh


def _smaps() -> dict[str, int]:
    out: dict[str, int] = {}
    cur = ""
    with open("/proc/self/smaps", encoding="ascii", errors="replace") as f:
        for line in f:
            parts = line.split()
            if parts and "-" in parts[0] and not parts[0].endswith(":"):
                cur = " ".join(parts[:1] + parts[5:])  # address range and file
                out[cur] = 0
            elif parts and parts[0] == "Rss:":
                out[cur] = int(parts[1])
    return out


def _status() -> str:
    with open("/proc/self/status", encoding="ascii") as f:
        rss = next(int(x.split()[1]) for x in f if x.startswith("VmRSS"))
    return (f"rss={rss / 1024:.1f} MB threads={len(os.listdir('/proc/self/task'))} "
            f"fds={len(os.listdir('/proc/self/fd'))}")


def subscriber(port: int, sets: dict[str, object]) -> None:
    """The subscriber: answers each line on stdin with its figures on stderr."""
    zc = zenoh.Config()
    for key, value in {"mode": "peer", "scouting/multicast/enabled": False,
                       "listen/endpoints": [f"tcp/127.0.0.1:{port}"], **sets}.items():
        zc.insert_json5(key, json.dumps(value))
    session = zenoh.open(zc)
    sub = session.declare_subscriber("probe/x", zenoh.handlers.RingChannel(1))
    got = [0]

    def run() -> None:
        while True:
            try:
                got[0] += len(sub.handler.recv().payload.to_bytes()) > 0
            except zenoh.ZError:
                return

    threading.Thread(target=run, daemon=True).start()
    print("READY", file=sys.stderr, flush=True)
    last = _smaps()
    for line in sys.stdin:
        if line.strip() == "q":
            break
        time.sleep(0.3)
        now = _smaps()
        grew = sorted(((now.get(k, 0) - last.get(k, 0), k) for k in now.keys() | last.keys()),
                      reverse=True)
        top = "; ".join(f"+{d} kB {k}" for d, k in grew[:3] if d > 100)
        print(f"{line.strip():>10} delivered={got[0]:>3} {_status()} {top}",
              file=sys.stderr, flush=True)
        last = now
    session.close()  # type: ignore[no-untyped-call]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="100,3000,5000,70000,200000")
    p.add_argument("--set", action="append", default=[], metavar="KEY=JSON")
    p.add_argument("--subscriber", type=int, help=argparse.SUPPRESS)
    args = p.parse_args()
    sets = {k: json.loads(v) for k, v in (s.split("=", 1) for s in args.set)}
    if args.subscriber is not None:
        subscriber(args.subscriber, sets)
        return
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cmd = [sys.executable, __file__, "--subscriber", str(port),
           *(a for kv in args.set for a in ("--set", kv))]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, text=True)
    assert proc.stdin is not None and proc.stderr is not None
    try:
        if proc.stderr.readline().strip() != "READY":
            raise SystemExit("the subscriber did not start")
        zc = zenoh.Config()
        zc.insert_json5("scouting/multicast/enabled", "false")
        zc.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
        session = zenoh.open(zc)
        pub = session.declare_publisher("probe/x")
        time.sleep(1.0)

        def report(tag: str) -> None:
            proc.stdin.write(tag + "\n")  # type: ignore[union-attr]
            proc.stdin.flush()  # type: ignore[union-attr]
            print(proc.stderr.readline().rstrip(), f"| publisher {_status()}", flush=True)  # type: ignore[union-attr]

        print(f"# subscriber --set {sets or 'none'}; MALLOC_ARENA_MAX="
              f"{os.environ.get('MALLOC_ARENA_MAX', 'unset')}")
        report("start")
        for size in (int(x) for x in args.sizes.split(",")):
            for _ in range(3):
                pub.put(b"x" * size)
                time.sleep(0.05)
            time.sleep(0.2)
            report(f"{size} B")
        pub.undeclare()  # type: ignore[no-untyped-call]
        session.close()  # type: ignore[no-untyped-call]
    finally:
        proc.stdin.write("q\n")
        proc.stdin.close()
        proc.wait(10)


if __name__ == "__main__":
    main()
