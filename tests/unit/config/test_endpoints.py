"""Endpoints are checked when a file is read, with the file and the key named (issue 20):
`mavlink.url: "udp:foo"` or port 99999 passed `homing check`, and a bad Zenoh locator
surfaced as a raw Json5Err with a Rust source path."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
import zenoh

from companion.cli import main
from companion.config import ZenohConfig, load_mission
from companion.endpoints import mavlink_url_problem, zenoh_error_text, zenoh_locator_problem
from companion.errors import ConfigError
from companion.io.zenoh_bus import session_config
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS

GOOD_MAVLINK = ["udpin:127.0.0.1:14550", "udp:0.0.0.0:14550", "udpout:192.168.1.20:14550",
                "tcp:localhost:5760", "tcpin:127.0.0.1:5762", "tcp:fc.local:5760",
                "/dev/ttyACM0", "/dev/serial/by-id/usb-ArduPilot_fmuv3-if00,921600",
                "/dev/ttyAMA0,57600", "COM3", "COM12,115200"]
BAD_MAVLINK = {"udp:foo": "HOST:PORT", "udpin:127.0.0.1:99999": "out of range",
               "udpin:127.0.0.1:0": "out of range", "tcp:127.0.0.1:": "no port",
               "tcp:127.0.0.1:x": "not a number", "udpin:300.1.1.1:14550": "IPv4",
               "udpin::14550": "no host", "serial:/dev/ttyS0": "unknown scheme",
               "/dev/ttyACM0,fast": "baud rate", "/dev/ttyACM0,0": "baud rate",
               "/dev/": "no device", "": "empty", "udpin:bad_host!:14550": "host name"}
GOOD_ZENOH = ["tcp/127.0.0.1:7447", "udp/10.0.0.2:7447", "tls/router.example.com:7447",
              "quic/[::1]:7447", "tcp/127.0.0.1:7447#iface=eth0",
              "unixsock-stream//tmp/zenoh.sock", "serial//dev/ttyUSB0"]
BAD_ZENOH = {"foo": "PROTOCOL/ADDRESS", "tcp/127.0.0.1": "HOST:PORT",
             "tcp/127.0.0.1:99999": "out of range", "bogus/x:1": "unknown protocol",
             "tcp/1.2.3:7447": "IPv4", "unixsock-stream/": "no address"}


@pytest.mark.parametrize("url", GOOD_MAVLINK)
def test_mavlink_urls_pymavlink_opens_are_accepted(url: str) -> None:
    assert mavlink_url_problem(url) is None


@pytest.mark.parametrize(("url", "why"), BAD_MAVLINK.items())
def test_bad_mavlink_urls_say_why(url: str, why: str) -> None:
    problem = mavlink_url_problem(url)
    assert problem is not None and why in problem


@pytest.mark.parametrize("locator", GOOD_ZENOH)
def test_zenoh_locators_are_accepted(locator: str) -> None:
    assert zenoh_locator_problem(locator) is None


@pytest.mark.parametrize(("locator", "why"), BAD_ZENOH.items())
def test_bad_zenoh_locators_say_why(locator: str, why: str) -> None:
    problem = zenoh_locator_problem(locator)
    assert problem is not None and why in problem


def test_port_0_is_any_free_port_for_a_zenoh_listener_only() -> None:
    assert zenoh_locator_problem("tcp/127.0.0.1:0", listen=True) is None
    assert zenoh_locator_problem("tcp/127.0.0.1:0", listen=False) is not None


def _mission(tmp_path: Path, **sections: object) -> Path:
    raw = yaml.safe_load((CONFIGS / "missions" / "default.yaml").read_text())
    for key, value in sections.items():
        raw[key] = {**raw.get(key, {}), **value}  # type: ignore[dict-item]
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize(("section", "value", "key"), [
    ("mavlink", {"url": "udp:foo"}, "mavlink.url"),
    ("mavlink", {"url": "udpin:127.0.0.1:99999"}, "mavlink.url"),
    ("zenoh", {"connect": ["tcp/127.0.0.1:7447", "tcp/127.0.0.1"]}, "zenoh.connect[1]"),
    ("zenoh", {"listen": ["Tcp/127.0.0.1:7447"]}, "zenoh.listen[0]"),
])
def test_homing_check_rejects_a_bad_endpoint_naming_file_and_key(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], section: str, value: object,
        key: str) -> None:
    path = _mission(tmp_path, **{section: value})
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"homing check: {path}: {key}: "), err


def test_a_world_file_endpoint_is_checked_too(tmp_path: Path) -> None:
    raw = yaml.safe_load((CONFIGS / "worlds" / "default.yaml").read_text())
    raw["mission"] = str(CONFIGS / "missions" / "default.yaml")
    raw["mavlink"] = {"url": "udpout:127.0.0.1:65536"}
    path = tmp_path / "w.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match=r"w\.yaml: mavlink\.url: .*out of range"):
        load_world(path)


def test_every_shipped_file_passes_the_endpoint_checks() -> None:
    for path in sorted((CONFIGS / "missions").glob("*.yaml")):
        load_mission(path)
    for path in sorted((CONFIGS / "worlds").glob("*.yaml")):
        load_world(path)


def test_zenohs_own_errors_are_one_line_without_rust_paths() -> None:
    # A real error from the Zenoh library: the locator check is bypassed on purpose.
    zc = zenoh.Config()
    with pytest.raises(zenoh.ZError) as raw:
        zc.insert_json5("connect/endpoints", json.dumps(["foo"]))
    assert ".rs:" in str(raw.value)  # what a user saw before
    text = zenoh_error_text(raw.value)
    assert ".rs" not in text and "Json5Err" not in text and "\n" not in text
    assert "<protocol>/<address>" in text and text.endswith("foo")
    with pytest.raises(ConfigError) as err:
        session_config(ZenohConfig(connect=["foo"]))
    assert ".rs" not in str(err.value) and "Json5Err" not in str(err.value)
