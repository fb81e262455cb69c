"""Refused Zenoh connections read from Zenoh's own log lines (companion.io.zenoh_refusals).

The lines are Zenoh 1.10's, as it wrote them to standard output on this project's sessions
(copied with their colour codes): refused TLS handshakes and sessions on the accepting side,
and lines that are not refusals (an admitted peer, this process's own refused attempt to
connect out). The tap itself runs in a child process, since it takes over file descriptor 1.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from companion.io.zenoh_refusals import is_counting_line, refusal
from tests.conftest import REPO

E = "\x1b"


def line(level: str, thread: str, target: str, message: str) -> str:
    colour = {"WARN": "33m ", "DEBUG": "34m", "ERROR": "31m"}[level]
    return (f"{E}[2m2026-12-25T07:56:28.797350Z{E}[0m {E}[{colour}{level}{E}[0m {thread}"
            f"ThreadId(05) {E}[2m{target}{E}[0m{E}[2m:{E}[0m {message}\n")


TLS = "zenoh_link_tls::unicast"
ACCEPT = "zenoh_transport::unicast::establishment::accept"
AT = " at /root/.cargo/git/checkouts/zenoh-9c599d5ef3e0480e/cc83980/io/zenoh-transport/src/" \
     "unicast/establishment/ext/auth/usrpwd.rs:424."
HINT = ". Hint: increase the system open file limit."


@pytest.mark.parametrize(("text", "reason"), [
    (line("WARN", "acc-0 ", TLS, "invalid peer certificate: BadSignature" + HINT),
     "TLS handshake: invalid peer certificate: BadSignature"),
    (line("WARN", "acc-0 ", TLS, "peer sent no certificates" + HINT),
     "TLS handshake: peer sent no certificates"),
    (line("WARN", "acc-0 ", TLS, "received corrupt message of type InvalidContentType" + HINT),
     "TLS handshake: received corrupt message of type InvalidContentType"),
    (line("DEBUG", "acc-0 ", ACCEPT, "UsrPwd extension - Recv OpenSyn. Invalid password." + AT),
     "session: UsrPwd extension - Recv OpenSyn. Invalid password"),
    (line("DEBUG", "acc-0 ", ACCEPT, "UsrPwd extension - Recv OpenSyn. Invalid user." + AT),
     "session: UsrPwd extension - Recv OpenSyn. Invalid user"),
    (line("DEBUG", "acc-0 ", ACCEPT, "UsrPwd extension - Recv InitSyn. Expected extension." + AT),
     "session: UsrPwd extension - Recv InitSyn. Expected extension"),
])
def test_a_refused_handshake_or_session_is_a_refusal_with_its_reason(text: str,
                                                                      reason: str) -> None:
    assert refusal(text) == reason
    assert is_counting_line(text)


@pytest.mark.parametrize("text", [
    line("DEBUG", "acc-0 ", ACCEPT, "New transport link accepted from 26532dc5 to ea9c6f97: "
                                    "TransportLinkUnicast { link: Link { src: tls/127.0.0.1:1 }"),
    line("DEBUG", "acc-0 ", TLS, "Accepted TLS connection on 127.0.0.1:17561: 127.0.0.1:33104. "
                                 "Common Name: camera."),
])
def test_an_admitted_peer_is_no_refusal(text: str) -> None:
    assert refusal(text) is None
    assert is_counting_line(text)  # the module's own lines: not passed on


@pytest.mark.parametrize("text", [
    # This process's own refused attempt to connect out (the opening side).
    line("ERROR", "net-0 ", "zenoh_transport::unicast::establishment::open",
         "Received a close message (reason GENERIC) in response to an OpenSyn on: tcp/1"),
    line("WARN", "", "zenoh::net::runtime::orchestrator",
         "Scouting delay elapsed before start conditions are met."),
    "a line a user printed\n",
    "2026-12-25 WARN something: else\n",
])
def test_other_lines_are_neither_refusals_nor_kept(text: str) -> None:
    assert refusal(text) is None
    assert not is_counting_line(text)


CHILD = r"""
import os, sys, time
from companion.io import zenoh_refusals
tap = zenoh_refusals.install()
print("before", flush=True)
os.write(1, sys.argv[1].encode())  # as Zenoh's threads write: straight to descriptor 1
os.write(1, sys.argv[2].encode())
print("after", flush=True)
end = time.monotonic() + 10
while tap.refused < 1 and time.monotonic() < end:
    time.sleep(0.01)
tap.close()
print("closed", flush=True)
sys.stderr.write(f"REFUSED {tap.refused} {tap.last_reason}\n")
"""


def test_the_tap_counts_refusals_and_passes_every_other_line_on() -> None:
    refused = line("WARN", "acc-0 ", TLS, "peer sent no certificates" + HINT)
    admitted = line("DEBUG", "acc-0 ", ACCEPT, "New transport link accepted from a to b")
    out = subprocess.run([sys.executable, "-c", CHILD, refused, admitted], cwd=REPO,
                         capture_output=True, text=True, timeout=60, check=True)

    assert out.stdout == "before\nafter\nclosed\n"
    assert "REFUSED 1 TLS handshake: peer sent no certificates" in out.stderr
    assert "zenoh refused a connection (TLS handshake: peer sent no certificates)" in out.stderr


def test_without_a_standard_output_the_tap_says_so_and_the_process_goes_on() -> None:
    child = ("import os; os.close(1)\n"
             "from companion.io import zenoh_refusals\n"
             "tap = zenoh_refusals.install(); tap.close()\n"
             "import sys; sys.stderr.write(f'REFUSED {tap.refused}\\n')\n")
    out = subprocess.run([sys.executable, "-c", child], cwd=REPO, capture_output=True,
                         text=True, timeout=60, check=True)
    assert "refused Zenoh connections are not counted: no standard output" in out.stderr
    assert "REFUSED 0" in out.stderr
