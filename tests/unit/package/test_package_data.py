"""The shipped configuration files are package data found through importlib.resources
(issue 20): the wheel lists every package, installs every file of configs/, and no module
finds them through a path relative to its own file."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from companion.cli import main
from companion.resources import resolve_config, shipped, shipped_configs, version
from tests.conftest import CONFIGS, REPO

PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]


def test_the_package_list_is_every_folder_with_an_init() -> None:
    found = {".".join(p.parent.relative_to(REPO).parts)
             for top in ("companion", "sim") for p in (REPO / top).rglob("__init__.py")}
    listed = set(SETUPTOOLS["packages"])
    assert listed - {"homing_configs"} == found
    assert SETUPTOOLS["package-dir"]["homing_configs"] == "configs"


def test_the_package_data_patterns_cover_every_shipped_file() -> None:
    files = {p for p in CONFIGS.rglob("*") if p.is_file() and "__pycache__" not in p.parts
             and p.name != "__init__.py"}
    covered = {p for pattern in SETUPTOOLS["package-data"]["homing_configs"]
               for p in CONFIGS.glob(pattern)}
    assert files and files == covered


def test_shipped_files_are_found_through_the_package() -> None:
    root = shipped_configs()
    # The editable install maps the package onto the repository's folder: the same files,
    # byte for byte (compared by content, not by path, so the test holds where the tests run
    # from a copy of the tree, as `make mutate`'s mutants/ folder does).
    def files(top: Path) -> set[Path]:
        return {p.relative_to(top) for p in top.rglob("*.yaml")}
    assert files(root) == files(CONFIGS) != set()
    assert shipped("worlds", "default.yaml").read_bytes() == \
        (CONFIGS / "worlds" / "default.yaml").read_bytes()


def test_a_shipped_file_named_by_its_repository_path_works_from_any_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    for name in ("configs/worlds/six.yaml", "worlds/six.yaml"):
        assert resolve_config(Path(name)) == shipped("worlds", "six.yaml")
    # A file of the user's own, or a missing one, is left alone.
    (tmp_path / "worlds").mkdir()
    (tmp_path / "worlds" / "six.yaml").write_text("x: 1\n")
    assert resolve_config(Path("worlds/six.yaml")) == Path("worlds/six.yaml")
    assert resolve_config(Path("configs/worlds/nope.yaml")) == Path("configs/worlds/nope.yaml")
    assert main(["check", "configs/missions/default.yaml"]) == 0
    assert "mission OK" in capsys.readouterr().out


def test_no_module_finds_the_configs_relative_to_its_own_file() -> None:
    pattern = re.compile(r"parents\[\d+\][^\n]*configs|parent[^\n]*/ \"configs\"")
    offenders = [str(p.relative_to(REPO)) for top in ("companion", "sim")
                 for p in (REPO / top).rglob("*.py")
                 if pattern.search(p.read_text(encoding="utf-8"))]
    assert offenders == []


def test_version_prints_the_projects_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"homing {PYPROJECT['project']['version']}"
    assert version() == PYPROJECT["project"]["version"]
