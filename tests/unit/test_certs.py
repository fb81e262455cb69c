"""``homing certs`` and ``homing keygen`` (companion.certs): what the files are, checked with
openssl itself (the chain verifies against the CA and not against another one, the names a
TLS client checks are there), the key modes, and the one-line errors."""

from __future__ import annotations

import shutil
import stat
import subprocess
from pathlib import Path

import pytest

from companion import certs
from companion.cli import main
from companion.errors import ConfigError
from companion.io.mavlink_link import load_signing_key

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")


def openssl(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["openssl", *args], capture_output=True, text=True, check=False)


@pytest.fixture(scope="module")
def two_cas(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    good, other = tmp_path_factory.mktemp("good"), tmp_path_factory.mktemp("other")
    certs.make_certs(good, ["companion", "camera"], ["localhost", "127.0.0.1", "10.0.0.7"])
    certs.make_certs(other, ["camera"])
    return good, other


def test_certificates_chain_to_their_own_ca_only(two_cas: tuple[Path, Path]) -> None:
    good, other = two_cas

    for name in ("companion", "camera"):
        ok = openssl("verify", "-CAfile", str(good / "ca.pem"), str(good / f"{name}.pem"))
        assert ok.returncode == 0, ok.stderr
    foreign = openssl("verify", "-CAfile", str(good / "ca.pem"), str(other / "camera.pem"))
    assert foreign.returncode != 0


def test_certificate_names_usages_and_key_match(two_cas: tuple[Path, Path]) -> None:
    good, _ = two_cas
    text = openssl("x509", "-in", str(good / "camera.pem"), "-noout", "-text").stdout
    ca_text = openssl("x509", "-in", str(good / "ca.pem"), "-noout", "-text").stdout

    assert "Subject: CN = camera" in text
    assert "DNS:localhost" in text and "IP Address:127.0.0.1" in text
    assert "IP Address:10.0.0.7" in text
    assert "TLS Web Server Authentication" in text and "TLS Web Client Authentication" in text
    assert "CA:FALSE" in text and "CA:TRUE" in ca_text
    pub_cert = openssl("x509", "-in", str(good / "camera.pem"), "-noout", "-pubkey").stdout
    pub_key = openssl("pkey", "-in", str(good / "camera.key"), "-pubout").stdout
    assert pub_cert and pub_cert == pub_key


def test_private_keys_are_owner_only(two_cas: tuple[Path, Path]) -> None:
    good, _ = two_cas
    for name in ("ca", "companion", "camera"):
        assert stat.S_IMODE((good / f"{name}.key").stat().st_mode) == 0o600


def test_existing_files_are_kept_without_force(tmp_path: Path) -> None:
    certs.make_certs(tmp_path, ["camera"])
    before = (tmp_path / "camera.pem").read_bytes()

    with pytest.raises(ConfigError, match="exists; pass --force"):
        certs.make_certs(tmp_path, ["camera"])
    assert (tmp_path / "camera.pem").read_bytes() == before
    certs.make_certs(tmp_path, ["camera"], force=True)
    assert (tmp_path / "camera.pem").read_bytes() != before


def test_a_node_added_later_is_signed_by_the_same_ca(tmp_path: Path) -> None:
    certs.make_certs(tmp_path, ["camera"])
    ca = (tmp_path / "ca.pem").read_bytes()

    written = certs.make_certs(tmp_path, ["ground"])
    assert (tmp_path / "ca.pem").read_bytes() == ca and tmp_path / "ca.pem" not in written
    for name in ("camera", "ground"):
        ok = openssl("verify", "-CAfile", str(tmp_path / "ca.pem"), str(tmp_path / f"{name}.pem"))
        assert ok.returncode == 0, ok.stderr
    serials = {openssl("x509", "-in", str(tmp_path / f"{n}.pem"), "-noout", "-serial").stdout
               for n in ("camera", "ground")}
    assert len(serials) == 2
    certs.make_certs(tmp_path, ["ground"], force=True, new_ca=True)
    assert (tmp_path / "ca.pem").read_bytes() != ca
    stale = openssl("verify", "-CAfile", str(tmp_path / "ca.pem"), str(tmp_path / "camera.pem"))
    assert stale.returncode != 0  # signed by the old CA
    (tmp_path / "ca.key").unlink()
    with pytest.raises(ConfigError, match=r"ca\.key: missing beside its pair"):
        certs.make_certs(tmp_path, ["other"])


def test_missing_openssl_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(certs.shutil, "which", lambda name: None)

    assert main(["certs", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "openssl: not found" in err
    assert not (tmp_path / "c").exists() or not any((tmp_path / "c").iterdir())


@pytest.mark.parametrize("names", [["ca"], ["../x"], ["a b"], []])
def test_bad_names_are_refused(tmp_path: Path, names: list[str]) -> None:
    with pytest.raises(ConfigError):
        certs.make_certs(tmp_path, names)


def test_keygen_writes_32_random_bytes_owner_only(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    a, b = tmp_path / "a.key", tmp_path / "b.key"

    assert main(["keygen", str(a)]) == 0 and main(["keygen", str(b)]) == 0
    assert len(a.read_bytes()) == 32 and a.read_bytes() != b.read_bytes()
    assert stat.S_IMODE(a.stat().st_mode) == 0o600
    assert load_signing_key(a) == a.read_bytes()  # what mavlink.signing_key_file reads
    old = a.read_bytes()
    assert main(["keygen", str(a)]) == 2  # no silent overwrite
    assert a.read_bytes() == old
    a.chmod(0o644)
    assert main(["keygen", str(a), "--force"]) == 0
    assert a.read_bytes() != old and stat.S_IMODE(a.stat().st_mode) == 0o600
    capsys.readouterr()


def test_keygen_from_a_passphrase_is_mavproxys_key(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    import io  # noqa: PLC0415

    monkeypatch.setattr("sys.stdin", io.StringIO("correct horse\n"))
    assert main(["keygen", str(tmp_path / "k"), "--passphrase"]) == 0
    # MAVProxy's signing module: key = sha256(passphrase); the digest of "correct horse"
    # from `printf 'correct horse' | openssl dgst -sha256`:
    expected = bytes.fromhex(
        "4104d36f8da2c254349f85836793ebe029e0c957063a34c91c2e9203187b5631")
    assert (tmp_path / "k").read_bytes() == expected
    with pytest.raises(ConfigError, match="empty passphrase"):
        certs.write_signing_key(tmp_path / "e", passphrase="")
