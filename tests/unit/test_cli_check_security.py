"""``homing check MISSION`` says who can steer the vehicle: the Zenoh locks in force, MAVLink
signing, and a warning where an open link is reachable from another computer
(docs/security.md). The missions are the shipped default with one section changed. The
addresses other than 127.0.0.1 here are only read from files: no test opens a socket on one
(``homing check`` opens none, and ``homing detect``'s loop is replaced)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pytest
import yaml

from companion.certs import make_certs, write_signing_key
from companion.cli import main
from tests.conftest import CONFIGS


def check(tmp_path: Path, capsys: pytest.CaptureFixture[str], **sections: dict[str, Any]
          ) -> list[str]:
    """The printout's security line and warnings for the default mission with ``sections``
    merged in."""
    raw = yaml.safe_load((CONFIGS / "missions" / "default.yaml").read_text())
    for name, values in sections.items():
        raw[name] = {**raw[name], **values}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(raw))
    assert main(["check", str(path)]) == 0
    lines = [x.strip() for x in capsys.readouterr().out.splitlines()]
    return [x for x in lines
            if x.startswith(("security", "warning: Zenoh", "warning: MAVLink", "warning: zenoh"))]


def test_the_shipped_mission_is_open_on_loopback_only_without_a_warning(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert check(tmp_path, capsys) == [
        "security (docs/security.md): Zenoh open (no TLS, no password, no access control), "
        "loopback only; MAVLink unsigned"]


def test_an_open_zenoh_endpoint_on_the_vehicle_network_is_a_warning(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lines = check(tmp_path, capsys, zenoh={"connect": [], "listen": ["tcp/192.168.1.20:7447"]})
    assert "reachable from other computers: tcp/192.168.1.20:7447" in lines[0]
    assert lines[1].startswith("warning: Zenoh is open on tcp/192.168.1.20:7447: any node")
    wildcard = check(tmp_path, capsys, zenoh={"connect": [], "listen": ["tcp/0.0.0.0:7447"]})
    assert wildcard[1].startswith("warning: Zenoh is open on tcp/0.0.0.0:7447")


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")
def test_tls_with_access_control_on_the_network_is_no_warning(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    make_certs(tmp_path / "pki", ["companion"])
    pki = tmp_path / "pki"
    tls = {"ca": str(pki / "ca.pem"), "cert": str(pki / "companion.pem"),
           "key": str(pki / "companion.key")}
    lines = check(tmp_path, capsys, zenoh={"connect": ["tls/192.168.1.20:7447"], "listen": [],
                                           "tls": tls,
                                           "access_control": {"bearings_from": ["camera"]}})
    assert lines == ["security (docs/security.md): Zenoh mutual TLS; bearings only from camera, "
                     "reachable from other computers: tls/192.168.1.20:7447; MAVLink unsigned"]
    no_acl = check(tmp_path, capsys, zenoh={"connect": ["tls/192.168.1.20:7447"], "listen": [],
                                            "tls": tls})
    assert "no access control (any admitted node may publish bearings)" in no_acl[0]
    assert len(no_acl) == 1


def test_unsigned_mavlink_to_another_computer_is_a_warning_and_signed_is_not(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lines = check(tmp_path, capsys, mavlink={"url": "udpout:192.168.1.10:14550"})
    assert lines[1].startswith("warning: MAVLink is unsigned on udpout:192.168.1.10:14550")
    key = tmp_path / "mavlink.key"
    write_signing_key(key)
    signed = check(tmp_path, capsys, mavlink={"url": "udpout:192.168.1.10:14550",
                                              "signing_key_file": str(key)})
    assert signed == ["security (docs/security.md): Zenoh open (no TLS, no password, no access "
                      "control), loopback only; MAVLink signed"]
    serial = check(tmp_path, capsys, mavlink={"url": "/dev/ttyAMA0,921600"})
    assert len(serial) == 1  # a wire to the flight controller: no network to warn about


CAMERA: dict[str, Any] = {
    "source": "zenoh:homing/camera/image",
    "calibration": {"width": 640, "height": 480,
                    "camera_matrix": [[240, 0, 319.5], [0, 240, 239.5], [0, 0, 1]]},
    "markers": {"ids": {0: "A", 1: "B"}},
    "attitude": {"source": "frame"},
}


def test_the_camera_node_listening_open_on_the_network_is_a_warning_in_check_and_at_start(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The camera's node is the one that listens in docs/security.md's example, so it is the
    one an intruder reaches."""
    pytest.importorskip("cv2")
    path = tmp_path / "camera.yaml"
    path.write_text(yaml.safe_dump({**CAMERA, "zenoh": {"connect": [],
                                                        "listen": ["tcp/0.0.0.0:7448"]}}))
    assert main(["check", str(path)]) == 0
    out = [x.strip() for x in capsys.readouterr().out.splitlines()]
    assert ("security (docs/security.md): Zenoh open (no TLS, no password, no access "
            "control), reachable from other computers: tcp/0.0.0.0:7448") in out
    assert any(x.startswith("warning: Zenoh is open on tcp/0.0.0.0:7448") for x in out)

    # homing detect says it when it starts (its loop replaced: no socket opens here).
    import companion.detect.node as node  # noqa: PLC0415

    final = {"frames": 0, "published": 0, "detections": {}, "rejected": {}, "latency_ms": {}}
    monkeypatch.setattr(node, "run_detect", lambda *a, **k: final)
    assert main(["detect", str(path)]) == 0
    assert any(r.getMessage().startswith("Zenoh is open on tcp/0.0.0.0:7448")
               for r in caplog.records)

    loopback = tmp_path / "loopback.yaml"
    loopback.write_text(yaml.safe_dump(CAMERA))
    assert main(["check", str(loopback)]) == 0
    assert "warning" not in capsys.readouterr().out


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")
def test_a_certificate_near_or_past_its_end_is_a_warning(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Past its end every peer refuses the node: the vehicle would stop getting bearings."""
    import datetime  # noqa: PLC0415

    from companion.certs import expiry_warnings, not_after  # noqa: PLC0415
    from companion.config import ZenohTls  # noqa: PLC0415

    pki = tmp_path / "pki"
    make_certs(pki, ["companion"], days=10)
    tls = {"ca": str(pki / "ca.pem"), "cert": str(pki / "companion.pem"),
           "key": str(pki / "companion.key")}
    lines = check(tmp_path, capsys, zenoh={"connect": ["tls/127.0.0.1:7447"], "listen": [],
                                           "tls": tls})
    soon = [x for x in lines if x.startswith("warning: zenoh.tls")]
    assert len(soon) == 2  # the CA's and the node's, both made for 10 days
    assert f"zenoh.tls.cert: {pki / 'companion.pem'} expires in 9 days" in soon[1]

    end = not_after(pki / "companion.pem")
    assert end is not None
    now = datetime.datetime.now(datetime.UTC)
    assert datetime.timedelta(days=9) < end - now <= datetime.timedelta(days=10)
    later = expiry_warnings(ZenohTls(**tls), now=end + datetime.timedelta(seconds=1))
    assert len(later) == 2 and "expired on" in later[1] and "every peer refuses" in later[1]
    early = expiry_warnings(ZenohTls(**tls), now=end - datetime.timedelta(days=31))
    assert early == []


def test_the_camera_files_attitude_link_signing_is_shown_and_a_bad_key_is_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("cv2")
    key = tmp_path / "mavlink.key"
    write_signing_key(key)
    attitude = {"source": "gimbal", "mavlink_url": "udpin:127.0.0.1:14560"}
    path = tmp_path / "camera.yaml"
    for extra, word in (({}, "unsigned"), ({"signing_key_file": str(key)}, "signed")):
        path.write_text(yaml.safe_dump({**CAMERA, "attitude": {**attitude, **extra}}))
        assert main(["check", str(path)]) == 0
        line = next(x for x in capsys.readouterr().out.splitlines() if "security" in x)
        assert line.endswith(f"; attitude MAVLink {word}")
    bad = tmp_path / "short.key"
    bad.write_bytes(b"0123456789")
    path.write_text(yaml.safe_dump({**CAMERA, "attitude": {**attitude,
                                                           "signing_key_file": str(bad)}}))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "attitude.signing_key_file: a key is 32 bytes" in err[0]
