"""Hypothesis strategies for fuzzing decoders: junk values and mutations of valid structures.

:func:`mutated` takes a valid document (a YAML mapping or a JSON message, as Python data) and
applies a few random mutations at random places: a value replaced by one of the wrong type,
NaN, +-inf, a huge number, a long string, a deeply nested list or mapping; a key deleted;
an unknown key added; a list emptied or grown. The result is what a broken file or a hostile
peer could hand the decoder.
"""

from __future__ import annotations

import copy
import math
from typing import Any

from hypothesis import strategies as st

HUGE_INTS = st.sampled_from([2**31, 2**32, 2**53 + 1, 2**63, 2**64, 10**30, -(2**63) - 1,
                             10**400])
SPECIAL_FLOATS = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324,
                                  -0.0, 1.7976931348623157e308])


def nested(depth: int, kind: str) -> Any:
    """A list (``kind == "list"``) or mapping nested ``depth`` deep."""
    value: Any = 0
    for _ in range(depth):
        value = [value] if kind == "list" else {"a": value}
    return value


DEEP = st.builds(nested, st.sampled_from([2, 10, 100, 1000, 5000]),
                 st.sampled_from(["list", "dict"]))

SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(), HUGE_INTS, st.floats(), SPECIAL_FLOATS,
    st.text(max_size=12), st.sampled_from(["", "auto", "nan", "inf", "1e999", "yes", "0x10",
                                           "A", "B", "\x00", "\u2603" * 3]),
)

JUNK: st.SearchStrategy[Any] = st.one_of(
    SCALARS,
    DEEP,
    st.lists(SCALARS, max_size=6),
    st.dictionaries(st.one_of(st.text(max_size=6), st.integers()), SCALARS, max_size=4),
    st.text(min_size=1000, max_size=3000),
)
"""Any value a YAML or JSON document can hold, with the awkward ones over-represented."""


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path to a value inside ``doc`` (dict keys and list indices), the root included."""
    out = [prefix]
    if len(prefix) >= 8:  # not into the deep junk a previous mutation put there
        return out
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.extend(_paths(v, (*prefix, i)))
    return out


def _get(doc: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        doc = doc[p]
    return doc


@st.composite
def mutated(draw: st.DrawFn, base: Any, max_mutations: int = 3,
            keys: tuple[str, ...] = ()) -> Any:
    """``base`` (deep-copied) with 0 to ``max_mutations`` random mutations.

    ``keys``: names worth trying as added keys besides random ones (e.g. the schema's own,
    at the wrong level).
    """
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(0, max_mutations))):
        paths = _paths(doc)
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add", "grow",
                                   "empty", "wrap"]))
        if not path:
            if op in ("replace", "wrap") and draw(st.booleans()):
                doc = draw(JUNK) if op == "replace" else [doc]
            continue
        parent = _get(doc, path[:-1])
        last = path[-1]
        if op == "replace":
            parent[last] = draw(JUNK)
        elif op == "delete":
            del parent[last]
        elif op == "wrap":
            parent[last] = draw(st.sampled_from([[parent[last]], {"x": parent[last]}]))
        target = parent[last] if op in ("add", "grow", "empty") else None
        if op == "add" and isinstance(target, dict):
            name = draw(st.one_of(st.text(max_size=8), st.sampled_from(keys or ("x",)),
                                  st.integers()))
            target[name] = draw(JUNK)
        elif op == "grow" and isinstance(target, list) and target:
            target.extend([target[-1]] * draw(st.sampled_from([1, 2, 70, 1000])))
        elif op == "empty" and isinstance(target, list | dict):
            target.clear()
    return doc
