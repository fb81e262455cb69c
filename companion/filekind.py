"""Which kind of file a YAML mapping is (world, mission, bench, camera), so that a command
given a file of the wrong kind says so instead of failing on its first unknown key::

    configs/missions/default.yaml: this is a mission file; `homing demo` takes a world file

The kind is read from the keys only the one kind has at its top level (a world's ``start``,
a mission's ``home``, a bench's ``worlds``, a camera file's ``markers`` or ``calibration``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from companion.errors import ConfigError
from companion.filedecode import read_yaml

Kind = Literal["world", "mission", "bench", "camera"]

_MARKS: tuple[tuple[Kind, tuple[str, ...]], ...] = (
    ("world", ("start",)),
    ("bench", ("worlds", "random_worlds", "controllers")),
    ("camera", ("markers", "calibration")),
    ("mission", ("home", "fov_deg")),
)


def kind_of(raw: dict[str, Any]) -> Kind | None:
    """The kind of file ``raw`` is, by its top-level keys; None if it has none of them."""
    for kind, keys in _MARKS:
        if any(k in raw for k in keys):
            return kind
    return None


def _article(kind: str) -> str:
    return "an" if kind[0] in "aeiou" else "a"


def expect_kind(raw: dict[str, Any], source: str | Path, command: str,
                wanted: Kind | tuple[Kind, ...]) -> Kind | None:
    """Check that ``raw`` (read from ``source``) is a file ``command`` takes.

    Returns the kind found (None when the file looks like none of them: the command's own
    validation then names the wrong key).

    Raises
    ------
    ConfigError
        ``source: this is a mission file; `homing demo` takes a world file``.
    """
    want = (wanted,) if isinstance(wanted, str) else wanted
    found = kind_of(raw)
    if found is not None and found not in want:
        takes = " or ".join(f"{_article(w)} {w}" for w in want)
        raise ConfigError(f"{source}: this is {_article(found)} {found} file; `homing {command}` "
                          f"takes {takes} file")
    return found


def read_expecting(path: Path, command: str, wanted: Kind | tuple[Kind, ...]) -> dict[str, Any]:
    """:func:`read_yaml` then :func:`expect_kind`."""
    raw = read_yaml(path)
    expect_kind(raw, path, command, wanted)
    return raw
