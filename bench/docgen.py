"""Generate docs/configuration.md from the msgspec structs of the four file kinds.

Run from the repository (after a key is added, renamed or given a new default)::

    .venv/bin/python bench/docgen.py > docs/configuration.md
    .venv/bin/python bench/docgen.py --check      # exit 1 when the file differs or a key
                                                  # has no description

Keys, types, ranges and defaults come from the structs themselves (``msgspec.inspect``):
:class:`companion.config.MissionFile`, :class:`sim.lockstep.world.WorldFile`,
:class:`companion.detect.camera_file.CameraFile` and :class:`sim.bench.command.BenchFile`.
Only the unit and the one-line meaning of each key live here, in :mod:`bench.docgen_keys`
(``DESCRIPTIONS``); a key without one, or a description of a key that no longer exists, is
an error, so the reference cannot drift (tests/unit/test_docs_configuration.py).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from bench.docgen_keys import DESCRIPTIONS, INTROS  # noqa: E402

OUTPUT = REPO / "docs" / "configuration.md"
COMMAND = ".venv/bin/python bench/docgen.py > docs/configuration.md"


def file_kinds() -> list[tuple[str, str, type[msgspec.Struct]]]:
    """(prefix, title, struct) of every file kind, in the document's order."""
    from companion.config import MissionFile  # noqa: PLC0415
    from companion.detect.camera_file import CameraFile  # noqa: PLC0415
    from sim.bench.command import BenchFile  # noqa: PLC0415
    from sim.lockstep.world import WorldFile  # noqa: PLC0415

    return [("mission", "Mission file (`homing fly`, `homing check`)", MissionFile),
            ("world", "World file (`homing sim`, `demo`, `simulate`, `check`)", WorldFile),
            ("camera", "Camera file (`homing detect`)", CameraFile),
            ("bench", "Bench file (`homing bench`)", BenchFile)]


def _bound(t: Any) -> str:
    parts = []
    for attr, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
        v = getattr(t, attr, None)
        if v is not None:
            parts.append(f"{sym} {v}")
    return f" ({', '.join(parts)})" if parts else ""


def type_name(t: Any) -> str:
    """A short human name of a msgspec type (with its range, if any)."""
    ins = msgspec.inspect
    if isinstance(t, ins.FloatType):
        return "number" + _bound(t)
    if isinstance(t, ins.IntType):
        return "integer" + _bound(t)
    if isinstance(t, ins.BoolType):
        return "bool"
    if isinstance(t, ins.StrType):
        return "string"
    if isinstance(t, ins.NoneType):
        return "null"
    if isinstance(t, ins.LiteralType):
        return " | ".join(f"`{v}`" for v in t.values)
    if isinstance(t, ins.UnionType):
        return " or ".join(type_name(x) for x in t.types)
    if isinstance(t, ins.ListType):
        inner = t.item_type
        if isinstance(inner, ins.StructType):
            return "list of mappings"
        return f"list of {type_name(inner)}"
    if isinstance(t, ins.DictType):
        return f"mapping {type_name(t.key_type)} -> {type_name(t.value_type)}"
    if isinstance(t, ins.StructType):
        return "mapping"
    return type(t).__name__.removesuffix("Type").lower()


def _default(f: Any) -> str:
    if f.required:
        return "**required**"
    value = f.default if f.default is not msgspec.NODEFAULT else f.default_factory()
    if isinstance(value, msgspec.Struct):
        return "(section)"
    return f"`{msgspec.json.encode(value).decode()}`"


def _struct_of(t: Any) -> Any:
    """The struct a field holds (directly, optionally, or as list items), else None."""
    ins = msgspec.inspect
    if isinstance(t, ins.StructType):
        return t
    if isinstance(t, ins.UnionType):
        structs = [x for x in t.types if isinstance(x, ins.StructType)]
        return structs[0] if structs else None
    if isinstance(t, ins.ListType) and isinstance(t.item_type, ins.StructType):
        return t.item_type
    return None


def keys(prefix: str, struct: type[msgspec.Struct]) -> Iterator[tuple[str, Any]]:
    """(dotted path, msgspec Field) of every key, depth first, in file order. A list of
    mappings is ``key[]``; its items' keys are ``key[].item``."""
    info = msgspec.inspect.type_info(struct)
    assert isinstance(info, msgspec.inspect.StructType)

    def walk(base: str, st: msgspec.inspect.StructType) -> Iterator[tuple[str, Any]]:
        for f in st.fields:
            path = f"{base}.{f.encode_name}"
            yield path, f
            inner = _struct_of(f.type)
            if inner is not None:
                sub = path + "[]" if isinstance(f.type, msgspec.inspect.ListType) else path
                yield from walk(sub, inner)

    yield from walk(prefix, info)


def all_paths() -> list[str]:
    """Every documented key path of every file kind."""
    return [path for prefix, _, st in file_kinds() for path, _ in keys(prefix, st)]


def problems() -> list[str]:
    """Keys without a description and descriptions of keys that do not exist."""
    paths = all_paths()
    out = [f"{p}: no description in bench/docgen_keys.py DESCRIPTIONS" for p in paths
           if p not in DESCRIPTIONS or not DESCRIPTIONS[p][1].strip()]
    known = set(paths)
    out += [f"{p}: described in bench/docgen_keys.py but no such key" for p in DESCRIPTIONS
            if p not in known]
    return out


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render() -> str:
    """The whole of docs/configuration.md."""
    lines = [
        "# Configuration reference",
        "",
        "Every key of the four file kinds, with its type, default and unit. Unknown keys are",
        "errors in every file (a misspelt key fails with the file, the key and a suggestion).",
        "Angles in files are degrees, lengths metres, times seconds; vectors and positions are",
        "NED (x north, y east, z down) unless a key says otherwise. Examples of whole files:",
        "[usage.md](usage.md) and `configs/`.",
        "",
        "This file is generated from the code's own definitions; do not edit it by hand. After a",
        f"key changes, regenerate it with `{COMMAND}`",
        "(a key also needs its unit and meaning in `bench/docgen_keys.py`; the test",
        "`tests/unit/test_docs_configuration.py` fails until both are done).",
        "",
    ]
    for prefix, title, st in file_kinds():
        lines += [f"## {title}", "", INTROS[prefix], "",
                  "| key | type | default | unit | meaning |", "| --- | --- | --- | --- | --- |"]
        for path, f in keys(prefix, st):
            unit, text = DESCRIPTIONS.get(path, ("", "**undocumented**"))
            shown = path.removeprefix(prefix + ".")
            lines.append(f"| `{shown}` | {_cell(type_name(f.type))} | {_cell(_default(f))} | "
                         f"{_cell(unit) or '-'} | {_cell(text)} |")
        lines.append("")
        if prefix == "mission":
            lines += _autopilot_defaults()
    return "\n".join(lines)


def _autopilot_defaults() -> list[str]:
    """The mission defaults that differ per ``mavlink.autopilot`` (companion.autopilot_defaults)."""
    from companion.autopilot_defaults import AUTOPILOT_DEFAULTS  # noqa: PLC0415

    lines = ["Defaults per autopilot: where `mavlink.autopilot` names one of these, its defaults",
             "replace the general ones above (a value the file sets still wins; `homing check`",
             "prints every value in force and whether it came from the file, the autopilot's",
             "defaults or the general default).", "",
             "| autopilot | key | default |", "| --- | --- | --- |"]
    for autopilot, sections in AUTOPILOT_DEFAULTS.items():
        pairs = [(f"{sec}.{key}", value) for sec, keys_ in sections.items()
                 for key, value in keys_.items()]
        if not pairs:
            lines.append(f"| `{autopilot}` | (none: the general defaults) | |")
        lines += [f"| `{autopilot}` | `{path}` | `{msgspec.json.encode(value).decode()}` |"
                  for path, value in pairs]
    return [*lines, ""]


def main(argv: list[str] | None = None) -> int:
    """Print the reference, or ``--check`` it against docs/configuration.md."""
    p = argparse.ArgumentParser(description="Generate docs/configuration.md from the structs.")
    p.add_argument("--check", action="store_true",
                   help="exit 1 when docs/configuration.md is stale or a key is undocumented")
    args = p.parse_args(argv)
    issues = problems()
    text = render()
    if args.check:
        if OUTPUT.read_text(encoding="utf-8") != text:
            issues.append(f"{OUTPUT.relative_to(REPO)} is stale: run {COMMAND}")
        for line in issues:
            print(f"docgen: {line}", file=sys.stderr)
        return 1 if issues else 0
    for line in issues:
        print(f"docgen: {line}", file=sys.stderr)
    sys.stdout.write(text)
    return 1 if issues else 0


if __name__ == "__main__":
    raise SystemExit(main())
