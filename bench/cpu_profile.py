"""Run a module under cProfile with the thread's CPU time as its clock (bench/latency.py --profile).

Usage: ``python bench/cpu_profile.py OUT.prof -m MODULE ARGS...``.

``python -m cProfile`` times with the wall clock: a call that waits (a lock, a socket that
wakes another process, a time slice lost to another process on a shared machine) is charged
the wait. Here the clock is ``time.thread_time`` (this thread's user + system CPU time), so
the profile adds up to the main thread's CPU share and a system call is charged what the kernel
spent in it (a UDP ``sendto`` on loopback delivers the datagram inside the call). Only the
main thread is profiled. The stats are written when the module returns or raises SystemExit.
"""

from __future__ import annotations

import cProfile
import runpy
import sys
import time


def main() -> int:
    if sys.argv[1:2] in (["-h"], ["--help"]):
        print(__doc__)
        return 0
    if len(sys.argv) < 4 or sys.argv[2] != "-m":
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    out, module = sys.argv[1], sys.argv[3]
    sys.argv = [module, *sys.argv[4:]]
    sys.path.insert(0, ".")
    prof = cProfile.Profile(time.thread_time)
    code = 0
    prof.enable()
    try:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 0
    finally:
        prof.disable()
        prof.dump_stats(out)
    return code


if __name__ == "__main__":
    raise SystemExit(main())
