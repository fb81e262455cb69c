"""docs/configuration.md is what bench/docgen.py generates from the structs, and every key of
every file kind has a unit and meaning (bench/docgen_keys.py).

Regenerate after a key changes: ``.venv/bin/python bench/docgen.py > docs/configuration.md``.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import msgspec
import pytest

from companion.config import MissionFile, TimeoutsConfig

REPO = Path(__file__).resolve().parents[2]


def _docgen() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_docgen", REPO / "bench" / "docgen.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("bench_docgen", module)
    spec.loader.exec_module(module)
    return module


DOCGEN = _docgen()


def test_every_key_is_described() -> None:
    assert DOCGEN.problems() == []


def test_the_file_is_the_generated_text() -> None:
    on_disk = (REPO / "docs" / "configuration.md").read_text(encoding="utf-8")
    assert on_disk == DOCGEN.render(), (
        "docs/configuration.md is stale: run .venv/bin/python bench/docgen.py > "
        "docs/configuration.md")


def test_every_struct_field_appears_with_its_default() -> None:
    # Independent of the generator's walk: the top-level fields of each struct, read with
    # msgspec.structs.fields, each appear as a row with the default msgspec fills in.
    sections = DOCGEN.render().split("\n## ")[1:]
    kinds = DOCGEN.file_kinds()
    assert len(sections) == len(kinds)
    for (prefix, _, struct), text in zip(kinds, sections, strict=True):
        for f in msgspec.structs.fields(struct):
            assert f"| `{f.encode_name}` |" in text, (prefix, f.name)
            if f.default is not msgspec.NODEFAULT and not isinstance(f.default, msgspec.Struct):
                row = next(line for line in text.splitlines()
                           if line.startswith(f"| `{f.encode_name}` |"))
                assert f"`{msgspec.json.encode(f.default).decode()}`" in row


class _Timeouts(TimeoutsConfig, frozen=True, forbid_unknown_fields=True):
    """The timeouts section with one key more (every real key kept, whatever they are)."""

    new_key_s: float = 1.0


class _Mission(MissionFile, frozen=True, forbid_unknown_fields=True):
    """The mission struct with one key more, as a branch that adds a key would have it."""

    timeouts: _Timeouts = msgspec.field(default_factory=_Timeouts)  # type: ignore[assignment]


def test_a_new_key_without_description_fails(monkeypatch: pytest.MonkeyPatch) -> None:
    kinds = DOCGEN.file_kinds()
    monkeypatch.setattr(DOCGEN, "file_kinds",
                        lambda: [("mission", kinds[0][1], _Mission), *kinds[1:]])
    assert DOCGEN.problems() == [
        "mission.timeouts.new_key_s: no description in bench/docgen_keys.py DESCRIPTIONS"]
    assert "**undocumented**" in DOCGEN.render()


def test_a_stale_description_fails(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(DOCGEN.DESCRIPTIONS, "mission.control.gone", ("s", "a removed key"))
    assert DOCGEN.problems() == [
        "mission.control.gone: described in bench/docgen_keys.py but no such key"]


def test_check_mode_exit_status(capsys: pytest.CaptureFixture[str]) -> None:
    assert DOCGEN.main(["--check"]) == 0
