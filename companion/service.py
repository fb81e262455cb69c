"""``homing service print|install``: systemd units for ``homing detect`` and ``homing fly``.

The units run the ``homing`` of the environment this command runs from (the ``bin`` folder
of ``sys.executable``: a venv, a pipx environment or the system's), restart on failure, start
after the network and ``mavlink-router.service``, and log to the journal. ``print`` writes them
to stdout; ``install`` writes them into a folder (default ``/etc/systemd/system``) and prints
the ``systemctl`` commands that start them. docs/hardware.md, "Run it as a service".
"""

from __future__ import annotations

import argparse
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

from companion.errors import ConfigError

UNIT_DIR = Path("/etc/systemd/system")
"""Where ``install`` writes by default (the administrator's units)."""

ENV_FILE = Path("/etc/default/homing")
"""The units' optional environment file: ``HOMING_FLY_ARGS``, ``HOMING_DETECT_ARGS``."""

DETECT_UNIT = "homing-detect.service"
FLY_UNIT = "homing-fly.service"

SUCCESS_EXIT_STATUS = "130 143"
"""Exit statuses that are a clean stop, not a failure: SIGINT (130) and SIGTERM (143), each
after the braking stop."""


@dataclass(frozen=True, slots=True)
class ServiceSpec:
    """What the units run.

    Attributes
    ----------
    homing : Path
        The ``homing`` executable (absolute).
    mission : Path
        The mission file ``homing fly`` flies (absolute).
    camera : Path | None
        The camera file of ``homing detect`` (absolute); None: no detect unit (an own pipeline
        publishes the bearings).
    user : str | None
        The account the services run as (None: root). It needs the serial port (``dialout``)
        and the camera (``video``).
    env_file : Path
        The optional environment file with extra flags.
    """

    homing: Path
    mission: Path
    camera: Path | None
    user: str | None = None
    env_file: Path = ENV_FILE


def homing_executable(python: str | None = None) -> Path:
    """The ``homing`` console script beside ``python`` (default: this interpreter).

    Raises
    ------
    ConfigError
        When that folder has no ``homing`` (an interpreter from outside the installation).
    """
    exe = Path(python or sys.executable)
    candidate = exe.parent / "homing"
    if not candidate.is_file():
        raise ConfigError(f"no 'homing' executable beside {exe} (expected {candidate}): run "
                          "`homing service` from the environment homing is installed in")
    return candidate.absolute()


FLY_NICE = -5
"""``Nice=`` of ``homing-fly.service``: the control loop ahead of the camera pipeline and the
rest of the computer's work. Measured (docs/benchmarks.md, "The control loop's rate under
load"): with six busy processes beside it on 2 cores, the loop sent 42.7 setpoints a second at
nice 0 and 59.1 at nice -5 (k = 4), of the 60 it sends on an idle machine."""


def _unit(description: str, after: list[str], exec_start: str, spec: ServiceSpec,
          identifier: str, wants: list[str], nice: int | None = None) -> str:
    lines = [
        "# Written by `homing service`; docs/hardware.md, \"Run it as a service\".",
        "[Unit]",
        f"Description={description}",
        f"Wants={' '.join(wants)}",
        f"After={' '.join(after)}",
        "",
        "[Service]",
        "Type=simple",
        f"EnvironmentFile=-{spec.env_file}",
        "Environment=PYTHONUNBUFFERED=1",
        f"ExecStart={exec_start}",
        "Restart=on-failure",
        "RestartSec=2",
        f"SuccessExitStatus={SUCCESS_EXIT_STATUS}",
        "TimeoutStopSec=10",
        "StandardOutput=journal",
        "StandardError=journal",
        f"SyslogIdentifier={identifier}",
    ]
    if nice is not None:
        lines.append(f"Nice={nice}")
    if spec.user is not None:
        lines.append(f"User={spec.user}")
    lines += ["", "[Install]", "WantedBy=multi-user.target", ""]
    return "\n".join(lines)


def render_units(spec: ServiceSpec) -> dict[str, str]:
    """The unit files' names and texts (``homing-fly.service``, and ``homing-detect.service``
    when a camera file is given)."""
    homing = shlex.quote(str(spec.homing))
    units: dict[str, str] = {}
    network = ["network-online.target", "mavlink-router.service"]
    if spec.camera is not None:
        units[DETECT_UNIT] = _unit(
            "homing detect: camera frames -> landmark bearings on Zenoh",
            network, f"{homing} detect {shlex.quote(str(spec.camera))} $HOMING_DETECT_ARGS",
            spec, "homing-detect", ["network-online.target"])
    after_fly = network + ([DETECT_UNIT] if spec.camera is not None else [])
    units[FLY_UNIT] = _unit(
        "homing fly: bearing-only homing (Zenoh bearings in, MAVLink setpoints out)",
        after_fly, f"{homing} fly {shlex.quote(str(spec.mission))} $HOMING_FLY_ARGS",
        spec, "homing-fly", ["network-online.target"], nice=FLY_NICE)
    return units


def systemctl_commands(names: list[str]) -> list[str]:
    """What to run after installing ``names``: reload, enable and start, watch."""
    short = " ".join(n.removesuffix(".service") for n in names)
    return [
        "sudo systemctl daemon-reload",
        f"sudo systemctl enable --now {short}",
        f"systemctl status {short}",
        "journalctl -u homing-fly -f",
        f"sudo systemctl stop {short}",
    ]


def install_units(units: dict[str, str], directory: Path) -> list[Path]:
    """Write ``units`` into ``directory`` (created if missing); the paths written."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        written = []
        for name, text in units.items():
            path = directory / name
            path.write_text(text, encoding="utf-8")
            written.append(path)
    except OSError as exc:
        raise ConfigError(f"{directory}: cannot write the units: {exc.strerror or exc} "
                          "(run with sudo, or choose --dir)") from exc
    return written


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``homing service`` sub-command."""
    p = sub.add_parser("service", help="systemd units for homing detect and homing fly",
                       description="Write systemd units that run `homing detect CAMERA` and "
                       "`homing fly MISSION` with this installation's homing, restart them on "
                       "failure, order them after the network and mavlink-router, and log to "
                       "the journal. `print` shows them; `install` writes them (then run the "
                       "systemctl commands it prints). See docs/hardware.md.")
    p.add_argument("action", choices=["print", "install"], help="print the units, or install them")
    p.add_argument("--mission", type=Path, default=Path("/etc/homing/mission.yaml"),
                   help="the mission homing fly flies (default: /etc/homing/mission.yaml)")
    p.add_argument("--camera", type=Path, default=Path("/etc/homing/camera.yaml"),
                   help="the camera file of homing detect (default: /etc/homing/camera.yaml)")
    p.add_argument("--no-detect", action="store_true",
                   help="no homing detect unit (your own pipeline publishes the bearings)")
    p.add_argument("--user", default=None,
                   help="run the services as this account (default: root)")
    p.add_argument("--env-file", type=Path, default=ENV_FILE,
                   help=f"optional environment file with HOMING_FLY_ARGS / HOMING_DETECT_ARGS "
                        f"(default: {ENV_FILE})")
    p.add_argument("--dir", type=Path, default=UNIT_DIR,
                   help=f"install: the folder to write to (default: {UNIT_DIR})")
    p.set_defaults(func=cmd_service)


def cmd_service(args: argparse.Namespace) -> int:
    """``homing service print|install``."""
    spec = ServiceSpec(homing=homing_executable(), mission=args.mission.absolute(),
                       camera=None if args.no_detect else args.camera.absolute(),
                       user=args.user, env_file=args.env_file.absolute())
    units = render_units(spec)
    if args.action == "print":
        for name, text in units.items():
            print(f"# --- {name}")
            print(text)
        return 0
    written = install_units(units, args.dir)
    for path in written:
        print(f"wrote {path}")
    if not spec.mission.is_file():
        print(f"note: {spec.mission} does not exist yet (homing fly will fail until it does)")
    print("then:")
    for line in systemctl_commands(list(units)):
        print(f"  {line}")
    return 0
