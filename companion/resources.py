"""The shipped configuration files (package ``homing_configs``) and the version.

The repository keeps them in its top-level ``configs/`` folder; the wheel installs that
folder as the package ``homing_configs`` (pyproject.toml), and the editable install maps
the same name onto the folder. Either way they are found through :mod:`importlib.resources`,
never through a path relative to this file, so ``homing demo`` runs from any folder.
"""

from __future__ import annotations

import importlib.metadata
import importlib.resources
from pathlib import Path

from companion.errors import ConfigError

CONFIGS_PACKAGE = "homing_configs"
KINDS = ("worlds", "missions", "bench", "cameras")
"""The shipped folders: world, mission, bench and camera files."""


def shipped_configs() -> Path:
    """The folder of the shipped configuration files (``worlds/``, ``missions/``,
    ``bench/``, ``cameras/``) as a real directory.

    Raises
    ------
    ConfigError
        The package is missing or not on a file system (a zipped install): the files are
        read with relative paths between them, so they must be real files.
    """
    try:
        root = importlib.resources.files(CONFIGS_PACKAGE)
    except ModuleNotFoundError as exc:
        raise ConfigError(f"the shipped configuration files ({CONFIGS_PACKAGE}) are not "
                          "installed; reinstall homing") from exc
    path = Path(str(root))
    if not (path / "worlds").is_dir():
        raise ConfigError(f"the shipped configuration files are not a folder on disk ({root}); "
                          "install homing unzipped")
    return path


def shipped(kind: str, name: str) -> Path:
    """One shipped file, e.g. ``shipped("worlds", "default.yaml")``."""
    return shipped_configs() / kind / name


def resolve_config(path: Path) -> Path:
    """``path`` if it exists; else, for a relative path that names a shipped file
    (``worlds/default.yaml`` or ``configs/worlds/default.yaml``), the shipped file; else
    ``path`` unchanged (the loader then says that it cannot read it).

    This lets the commands of the documentation (``homing check
    configs/missions/default.yaml``) run outside a checkout, on the installed copies.
    """
    if path.exists() or path.is_absolute():
        return path
    parts = path.parts
    if parts[:1] == ("configs",):
        parts = parts[1:]
    if len(parts) >= 2 and parts[0] in KINDS:
        try:
            candidate = shipped_configs().joinpath(*parts)
        except ConfigError:
            return path
        if candidate.is_file():
            return candidate
    return path


def version() -> str:
    """The installed distribution's version (``homing --version``)."""
    try:
        return importlib.metadata.version("homing")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"
