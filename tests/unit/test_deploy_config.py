"""configs/deploy/main.conf, the shipped mavlink-router configuration, routes to the ports the
shipped mission and camera file listen on, and opens nothing but the flight controller's UART
and loopback UDP."""

from __future__ import annotations

import configparser
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "configs" / "deploy"


def _router_conf() -> configparser.ConfigParser:
    # mavlink-router's syntax: [Type name] sections, Key = Value, '#' comment lines.
    cp = configparser.ConfigParser(interpolation=None, strict=True, delimiters=("=",),
                                   comment_prefixes=("#",), inline_comment_prefixes=None)
    cp.optionxform = str  # type: ignore[assignment,method-assign]
    cp.read_string((DEPLOY / "main.conf").read_text(encoding="utf-8"))
    return cp


def _udp_targets(cp: configparser.ConfigParser) -> dict[str, tuple[str, str, int]]:
    return {s.split()[1]: (cp[s]["Mode"].lower(), cp[s]["Address"], int(cp[s]["Port"]))
            for s in cp.sections() if s.startswith("UdpEndpoint ")}


def _port(url: str) -> int:
    return int(url.rsplit(":", 1)[1])


def test_router_serves_the_shipped_mission_and_camera_ports() -> None:
    cp = _router_conf()
    udp = _udp_targets(cp)
    mission = yaml.safe_load((REPO / "configs" / "missions" / "default.yaml").read_text())
    camera = yaml.safe_load((REPO / "configs" / "cameras" / "usb_gimbal.yaml").read_text())
    fly_url = mission.get("mavlink", {}).get("url", "udpin:127.0.0.1:14550")
    assert fly_url.startswith("udpin:127.0.0.1:")
    # udpin on the companion: the router sends to it (Normal mode), the companion answers.
    assert udp["homing-fly"] == ("normal", "127.0.0.1", _port(fly_url))
    assert camera["attitude"]["mavlink_url"].startswith("udpin:127.0.0.1:")
    assert udp["homing-detect"] == ("normal", "127.0.0.1", _port(camera["attitude"]["mavlink_url"]))
    assert "groundstation" in udp


def test_router_opens_only_the_uart_and_loopback() -> None:
    cp = _router_conf()
    assert cp["General"]["TcpServerPort"] == "0"
    uarts = [s for s in cp.sections() if s.startswith("UartEndpoint ")]
    assert len(uarts) == 1 and cp[uarts[0]]["Device"].startswith("/dev/")
    assert int(cp[uarts[0]]["Baud"]) == 921600
    assert all(addr == "127.0.0.1" for _, addr, _ in _udp_targets(cp).values())
    assert not [s for s in cp.sections() if s.startswith("TcpEndpoint")]


def test_environment_file_names_the_units_variables() -> None:
    text = (DEPLOY / "homing.default").read_text(encoding="utf-8")
    assigned = {line.split("=", 1)[0] for line in text.splitlines()
                if line and not line.startswith("#")}
    assert assigned == {"HOMING_FLY_ARGS", "HOMING_DETECT_ARGS"}
