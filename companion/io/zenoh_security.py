"""Zenoh's own security from the ``zenoh`` section: TLS, user-password, access control.

:func:`security_items` turns :class:`companion.config.ZenohConfig`'s ``tls``, ``auth`` and
``access_control`` into Zenoh 1.x configuration items (key path, JSON value) that
:func:`companion.io.zenoh_bus.session_config` inserts:

- ``tls`` -> ``transport/link/tls/{root_ca_certificate, listen_certificate,
  listen_private_key, connect_certificate, connect_private_key, enable_mtls,
  verify_name_on_connect}`` and ``transport/link/protocols: [tls]`` (the node opens and
  accepts TLS links only). Every ``connect``/``listen`` endpoint must be ``tls/HOST:PORT``:
  a ``tcp/`` one beside it would be refused anyway, and this says so before flying.
- ``auth`` -> ``transport/auth/usrpwd/{user, password, dictionary_file}``.
- ``access_control`` -> Zenoh's ``access_control`` with ``default_permission: deny`` and
  three rules: every declaration, query and reply allowed both ways, every put and delete
  allowed out, and puts in allowed only on ``bearings_key`` from ``bearings_from`` and on
  ``status_key`` from ``status_from`` (a name matches a certificate's common name or a user
  name). A peer that matches no subject gets the default: denied.

Zenoh refuses a peer without a certificate signed by the CA (or with wrong credentials)
while the session is being established and drops a denied put at ingress; neither is
reported to the application by Zenoh's Python API (1.10): they appear in Zenoh's own log
(``RUST_LOG=warn``, enabled by :func:`enable_zenoh_log`), from which ``homing fly`` counts
the refused connections (companion.io.zenoh_refusals). What the application sees is the
links that did open, with the name they authenticated as (:class:`PeerLog`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
from typing import Any

import zenoh

from companion.config import ZenohAccessControl, ZenohConfig
from companion.errors import ConfigError
from companion.io import zenoh_refusals

log = logging.getLogger(__name__)

EVENT_RING = 64
"""Link events Zenoh keeps for :class:`PeerLog` between two polls."""

ALLOWED_BOTH_WAYS = ["declare_subscriber", "declare_queryable", "query", "reply",
                     "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"]
"""Zenoh ACL message kinds that never carry a bearing or a status: allowed in and out."""


def _readable(path: str, key: str) -> str:
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise ConfigError(f"{path}: zenoh.{key}: cannot read: {exc.strerror or exc}") from None
    return path


def _tls_items(config: ZenohConfig) -> list[tuple[str, Any]]:
    tls = config.tls
    if tls is None:
        return []
    for section, endpoints in (("connect", config.connect), ("listen", config.listen)):
        for ep in endpoints:
            if not ep.startswith("tls/"):
                raise ConfigError(f"zenoh.{section}: {ep!r}: with zenoh.tls set every endpoint "
                                  "is tls/HOST:PORT")
    if (tls.cert is None) != (tls.key is None):
        raise ConfigError("zenoh.tls: give both cert and key, or neither")
    if tls.cert is None and (tls.mutual or config.listen):
        need = "mutual TLS" if tls.mutual else "a tls/ listen endpoint"
        raise ConfigError(f"zenoh.tls: {need} needs this node's cert and key")
    pre = "transport/link/tls/"
    items: list[tuple[str, Any]] = [
        ("transport/link/protocols", ["tls"]),
        (pre + "root_ca_certificate", _readable(tls.ca, "tls.ca")),
        (pre + "enable_mtls", tls.mutual),
        (pre + "verify_name_on_connect", tls.verify_name),
    ]
    if tls.cert is not None and tls.key is not None:
        cert, key = _readable(tls.cert, "tls.cert"), _readable(tls.key, "tls.key")
        items += [(pre + "listen_certificate", cert), (pre + "listen_private_key", key),
                  (pre + "connect_certificate", cert), (pre + "connect_private_key", key)]
    return items


def _auth_items(config: ZenohConfig) -> list[tuple[str, Any]]:
    auth = config.auth
    if auth is None:
        return []
    if (auth.user is None) != (auth.password is None):
        raise ConfigError("zenoh.auth: give both user and password, or neither")
    if auth.user is None and auth.dictionary_file is None:
        raise ConfigError("zenoh.auth: give user and password, a dictionary_file, or both")
    pre = "transport/auth/usrpwd/"
    items: list[tuple[str, Any]] = []
    if auth.user is not None:
        items += [(pre + "user", auth.user), (pre + "password", auth.password)]
    if auth.dictionary_file is not None:
        items.append((pre + "dictionary_file",
                      _readable(auth.dictionary_file, "auth.dictionary_file")))
    return items


def access_control_json(acl: ZenohAccessControl, bearings_key: str,
                        status_key: str) -> dict[str, Any]:
    """Zenoh's ``access_control`` value for ``acl`` (module docstring)."""
    rules: list[dict[str, Any]] = [
        {"id": "declarations", "messages": ALLOWED_BOTH_WAYS, "flows": ["ingress", "egress"],
         "permission": "allow", "key_exprs": ["**"]},
        {"id": "publish_out", "messages": ["put", "delete"], "flows": ["egress"],
         "permission": "allow", "key_exprs": ["**"]},
    ]
    subjects: list[dict[str, Any]] = [{"id": "anyone"}]
    policies: list[dict[str, Any]] = [
        {"id": "anyone", "rules": ["declarations", "publish_out"], "subjects": ["anyone"]}]
    for what, key, names in (("bearings", bearings_key, acl.bearings_from),
                             ("status", status_key, acl.status_from)):
        if not names:
            continue  # nobody may publish it here: the default (deny) does that
        rules.append({"id": f"{what}_in", "messages": ["put"], "flows": ["ingress"],
                      "permission": "allow", "key_exprs": [key]})
        subjects += [{"id": f"{what}_cert", "cert_common_names": list(names)},
                     {"id": f"{what}_user", "usernames": list(names)}]
        policies.append({"id": f"{what}_in", "rules": [f"{what}_in"],
                         "subjects": [f"{what}_cert", f"{what}_user"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def security_items(config: ZenohConfig) -> list[tuple[str, Any]]:
    """Zenoh config items (key path, JSON value) for ``config``'s tls, auth, access_control.

    Raises
    ------
    ConfigError
        A file that cannot be read, an endpoint that is not ``tls/`` with TLS on, a half
        pair (cert without key, user without password), or access control with nothing to
        name peers by (neither mutual TLS nor a ``dictionary_file``).
    """
    items = _tls_items(config) + _auth_items(config)
    acl = config.access_control
    if acl is not None:
        mutual = config.tls is not None and config.tls.mutual
        users = config.auth is not None and config.auth.dictionary_file is not None
        if not (mutual or users):
            raise ConfigError("zenoh.access_control: names peers by certificate or user name: "
                              "set zenoh.tls (mutual) or zenoh.auth.dictionary_file too")
        for name in [*acl.bearings_from, *acl.status_from]:
            if not name:
                raise ConfigError("zenoh.access_control: an empty peer name")
        items.append(("access_control",
                      access_control_json(acl, config.bearings_key, config.status_key)))
    return items


def enable_zenoh_log() -> None:
    """Zenoh's own log on stdout at ``RUST_LOG``'s level if that is set (refused TLS
    handshakes and credentials are WARN lines there); nothing otherwise. Idempotent."""
    if os.environ.get("RUST_LOG") and not zenoh_refusals.log_ready():
        zenoh.try_init_log_from_env()  # type: ignore[no-untyped-call]


class PeerLog:
    """Counts and logs the Zenoh links of a session as they open and close, with the name
    the peer authenticated as (its TLS certificate's common name; None over tcp/).

    No thread of its own (a Python callback would cost one per session): Zenoh queues the
    link events in a ring of :data:`EVENT_RING` (the oldest dropped beyond), and
    :meth:`poll` takes them off, counts and logs them. The bus polls from its publishing
    thread (every put), so the companion logs a new peer within one status period.
    """

    def __init__(self, session: zenoh.Session) -> None:
        self.opened = 0
        """Links opened so far (peers admitted: a refused handshake never opens one)."""
        self.closed = 0
        """Links closed so far."""
        self.names: list[str | None] = []
        """Authenticated names of the links opened, in order (the last 100)."""
        self._lock = threading.Lock()
        self._listener = session.info.declare_link_events_listener(
            zenoh.handlers.RingChannel(EVENT_RING), history=True)  # links open already too
        self._handler = self._listener.handler

    def poll(self) -> None:
        """Count and log (INFO) the link events queued since the last call; never blocks."""
        with self._lock:
            while True:
                try:
                    event = self._handler.try_recv()
                except zenoh.ZError:
                    return  # listener undeclared
                if event is None:
                    return
                link = event.link
                opened = event.kind == zenoh.SampleKind.PUT
                if opened:
                    self.opened += 1
                    self.names = [*self.names[-99:], link.auth_identifier]
                else:
                    self.closed += 1
                log.info("zenoh link %s %s (peer %s, authenticated as %s)", link.dst,
                         "opened" if opened else "closed", link.zid,
                         link.auth_identifier or "-")

    def close(self) -> None:
        """Stop listening (idempotent; the session's close also ends it)."""
        with contextlib.suppress(zenoh.ZError):
            self._listener.undeclare()  # type: ignore[no-untyped-call]
