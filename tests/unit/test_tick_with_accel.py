"""companion.tick._with_accel (the safety filter's command in the law's step) is
``dataclasses.replace(hs, accel_ned_m_s2=accel)``: every other field carried over, whatever
fields HomingStep has (a field added to it and not to the helper fails here).

Each field gets a distinct value of its declared type (not an ``object()``: under the opt-in
mypyc build, ``make install-compiled``, HomingStep is a compiled class that checks its
fields' types), so a field taken from the wrong place shows. A compiled class keeps a bool
or a float unboxed, so those are compared by value, the others by identity."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np

from companion.core.field import FieldValue
from companion.core.homing import HomingStep
from companion.tick import _with_accel

HOMING_PY = Path(__file__).resolve().parents[2] / "companion" / "core" / "homing.py"


def declared_types() -> dict[str, str]:
    """HomingStep's fields and their annotations as written in its source (a compiled class's
    ``dataclasses.fields`` do not carry them)."""
    tree = ast.parse(HOMING_PY.read_text(encoding="utf-8"))
    cls = next(n for n in ast.walk(tree) if isinstance(n, ast.ClassDef) and n.name == "HomingStep")
    return {n.target.id: ast.unparse(n.annotation) for n in cls.body
            if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)}


def distinct_value(annotation: str, n: int) -> object:
    """A value for a field declared ``annotation`` (HomingStep's, as a string), distinct for
    each ``n`` (bools alternate)."""
    if "FloatArray" in annotation:
        return np.full(3, float(n))
    if annotation.startswith("FieldValue"):
        return object.__new__(FieldValue)  # a distinct instance of the declared type
    if annotation.startswith("tuple[str"):
        return (f"L{n}",)
    if annotation == "bool":
        return n % 2 == 0
    if annotation.startswith("float"):
        return float(n) + 0.25
    raise AssertionError(f"HomingStep has a field of a type this test does not know: "
                         f"{annotation!r} (add a distinct value for it)")


def test_with_accel_is_replace_with_every_field_carried() -> None:
    fields = dataclasses.fields(HomingStep)
    types = declared_types()
    assert [f.name for f in fields] == list(types)
    values = {f.name: distinct_value(types[f.name], n) for n, f in enumerate(fields)}
    hs = HomingStep(**values)  # type: ignore[arg-type]
    accel = np.array([0.1, -0.2, 0.3])
    got = _with_accel(hs, accel)
    want = dataclasses.replace(hs, accel_ned_m_s2=accel)
    for f in fields:
        a, b = getattr(got, f.name), getattr(want, f.name)
        if isinstance(b, bool | float):
            assert type(a) is type(b) and a == b, f.name
        else:
            assert a is b, f.name
    assert got.accel_ned_m_s2 is accel
