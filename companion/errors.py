"""Error hierarchy (DESIGN.md): one base, split by who is at fault.

- ``ConfigError``: a mission, world or bench file (or a flag) is wrong. The
  message names the file, the key path and the reason on one line.
- ``LocalProtocolError``: *we* tried to build something invalid (a bug or a
  bad argument on our side), in the spirit of h11's LocalProtocolError.
- ``RemoteProtocolError``: the peer sent garbage. Decoders raise this and
  nothing else on bad input; callers log, count and drop.
"""

from __future__ import annotations


class CompanionError(Exception):
    """Base of every error this project raises on purpose."""


class ConfigError(CompanionError, ValueError):
    """A configuration file or command-line value is invalid."""


class LocalProtocolError(CompanionError):
    """We tried to encode or send something that breaks the protocol."""


class RemoteProtocolError(CompanionError):
    """A peer sent bytes or a payload that breaks the protocol."""
