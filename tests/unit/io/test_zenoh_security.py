"""The ``zenoh.tls`` / ``zenoh.auth`` / ``zenoh.access_control`` keys -> Zenoh 1.x config
(companion.io.zenoh_security): the values land on Zenoh's own keys (read back from a
zenoh.Config, so a key Zenoh does not know fails here), the mission and camera files accept
them, and the combinations that would leave the bus open are one-line errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import msgspec
import pytest
import zenoh

from companion.config import ZenohAccessControl, ZenohAuth, ZenohConfig, ZenohTls
from companion.errors import ConfigError
from companion.io.zenoh_bus import session_config


@pytest.fixture
def pem(tmp_path: Path) -> dict[str, str]:
    files = {}
    for name in ("ca.pem", "node.pem", "node.key", "users.txt"):
        (tmp_path / name).write_text("x\n")
        files[name] = str(tmp_path / name)
    return files


def tls_cfg(pem: dict[str, str], **kw: Any) -> ZenohConfig:
    base: dict[str, Any] = {"connect": ["tls/127.0.0.1:7447"], "listen": ["tls/127.0.0.1:7448"],
                            "tls": ZenohTls(ca=pem["ca.pem"], cert=pem["node.pem"],
                                            key=pem["node.key"])}
    base.update(kw)
    return ZenohConfig(**base)


def get(zc: zenoh.Config, key: str) -> Any:
    return json.loads(zc.get_json(key))


def test_default_has_no_security_and_plain_tcp() -> None:
    zc = session_config(ZenohConfig())

    assert get(zc, "transport/link/tls/root_ca_certificate") is None
    assert get(zc, "transport/auth/usrpwd/user") is None
    assert get(zc, "access_control/enabled") is False
    assert get(zc, "connect/endpoints") == ["tcp/127.0.0.1:7447"]


def test_tls_lands_on_zenoh_keys(pem: dict[str, str]) -> None:
    zc = session_config(tls_cfg(pem))
    tls = get(zc, "transport/link/tls")

    assert tls["root_ca_certificate"] == pem["ca.pem"]
    assert tls["listen_certificate"] == tls["connect_certificate"] == pem["node.pem"]
    assert tls["listen_private_key"] == tls["connect_private_key"] == pem["node.key"]
    assert tls["enable_mtls"] is True and tls["verify_name_on_connect"] is True
    assert get(zc, "transport/link/protocols") == ["tls"]


def test_auth_lands_on_zenoh_keys(pem: dict[str, str]) -> None:
    zc = session_config(ZenohConfig(auth=ZenohAuth(user="cam", password="pw",
                                                   dictionary_file=pem["users.txt"])))

    assert get(zc, "transport/auth/usrpwd") == {"user": "cam", "password": "pw",
                                                "dictionary_file": pem["users.txt"]}


def test_access_control_only_lets_the_named_peers_put(pem: dict[str, str]) -> None:
    cfg = tls_cfg(pem, bearings_key="v/bearings", status_key="v/status",
                  access_control=ZenohAccessControl(bearings_from=["cam1", "cam2"],
                                                    status_from=[]))
    acl = get(session_config(cfg), "access_control")
    subjects = {s["id"]: s for s in acl["subjects"]}
    policies = {p["id"]: p for p in acl["policies"]}

    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    # A put into this node: only on the bearings key, only from the cameras.
    ins = [r for r in acl["rules"] if "put" in r["messages"] and "ingress" in r["flows"]]
    assert [r["key_exprs"] for r in ins] == [["v/bearings"]]
    granted = {n for p in policies.values() if ins[0]["id"] in p["rules"]
               for s in p["subjects"] for n in (subjects[s]["cert_common_names"] or [])
               + (subjects[s]["usernames"] or [])}
    assert granted == {"cam1", "cam2"}
    # Puts out (status) and every declaration are allowed to anyone.
    assert any(r["flows"] == ["egress"] and "put" in r["messages"] for r in acl["rules"])
    assert any("declare_subscriber" in r["messages"] and r["key_exprs"] == ["**"]
               for r in acl["rules"])


@pytest.mark.parametrize(("kw", "match"), [
    ({"connect": ["tcp/127.0.0.1:7447"]}, r"zenoh.connect: 'tcp/127.0.0.1:7447': .*tls/"),
    ({"listen": ["udp/127.0.0.1:7447"]}, r"zenoh.listen: .*tls/"),
])
def test_tls_with_a_plain_endpoint_is_refused(pem: dict[str, str], kw: dict[str, Any],
                                              match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        session_config(tls_cfg(pem, **kw))


def test_unreadable_file_names_the_file_and_key(pem: dict[str, str], tmp_path: Path) -> None:
    cfg = tls_cfg(pem, tls=ZenohTls(ca=str(tmp_path / "nope.pem"), cert=pem["node.pem"],
                                     key=pem["node.key"]))
    with pytest.raises(ConfigError, match=r"nope.pem: zenoh.tls.ca: cannot read"):
        session_config(cfg)


@pytest.mark.parametrize(("tls", "match"), [
    ({"cert": "node.pem"}, "both cert and key"),
    ({}, "mutual TLS needs this node's cert and key"),
])
def test_half_tls_is_refused(pem: dict[str, str], tls: dict[str, str], match: str) -> None:
    spec = ZenohTls(ca=pem["ca.pem"], **{k: pem[v] for k, v in tls.items()})
    with pytest.raises(ConfigError, match=match):
        session_config(tls_cfg(pem, listen=[], tls=spec))


def test_access_control_without_names_to_match_is_refused(pem: dict[str, str]) -> None:
    # Over plain tcp/ no peer carries a certificate or user name: no camera could be allowed.
    with pytest.raises(ConfigError, match=r"zenoh\.access_control: names peers"):
        session_config(ZenohConfig(access_control=ZenohAccessControl()))
    with pytest.raises(ConfigError, match=r"zenoh\.access_control: names peers"):
        session_config(tls_cfg(pem, tls=ZenohTls(ca=pem["ca.pem"], cert=pem["node.pem"],
                                                   key=pem["node.key"], mutual=False),
                               access_control=ZenohAccessControl()))


def test_auth_half_pair_is_refused() -> None:
    with pytest.raises(ConfigError, match="both user and password"):
        session_config(ZenohConfig(auth=ZenohAuth(user="cam")))


def test_mission_and_camera_files_carry_the_keys() -> None:
    raw = {"connect": ["tls/127.0.0.1:7447"], "tls": {"ca": "c", "cert": "p", "key": "k"},
           "auth": {"user": "u", "password": "p"},
           "access_control": {"bearings_from": ["camera"]}}
    z = msgspec.convert(raw, ZenohConfig)
    assert z.tls == ZenohTls(ca="c", cert="p", key="k")
    assert z.access_control is not None and z.access_control.status_from == ["companion"]
    with pytest.raises(msgspec.ValidationError, match="unknown field"):
        msgspec.convert({"tls": {"ca": "c", "certificate": "p"}}, ZenohConfig)

    from companion.detect.camera_file import build_camera  # noqa: PLC0415
    from tests.unit.detect.test_camera_file import CONFIGS, INLINE  # noqa: PLC0415

    setup = build_camera({**INLINE, "zenoh": {"tls": {"ca": "c", "cert": "p", "key": "k"},
                                              "auth": {"user": "camera", "password": "pw"}}},
                         "cam.yaml", CONFIGS)
    assert setup.zenoh.tls == ZenohTls(ca="c", cert="p", key="k")
    assert setup.zenoh.auth == ZenohAuth(user="camera", password="pw")
