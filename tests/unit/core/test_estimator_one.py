"""companion.core.estimator_one.tracked_rows lays the tracker's output out as the batched code
does (companion.core.safety.mission_rows): mission order, foreign ids ignored, no rates as rate
0 with an infinite sigma, no lags as an infinite lag, an id given twice as its last row; and
its one-entry memo (the safety filter and the gain schedule lay out the same output in one
tick) answers only for the same object and an equal index."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.estimator_one import tracked_rows
from companion.core.safety import mission_rows
from companion.core.types import TrackedBearings


def _random_tracked(rng: np.random.Generator, ids: tuple[str, ...], d: int) -> TrackedBearings:
    names = [lid for lid in ids if rng.random() < 0.8]
    rng.shuffle(names)
    if names and rng.random() < 0.3:
        names.append(names[int(rng.integers(len(names)))])  # an id twice
    if rng.random() < 0.3:
        names.insert(int(rng.integers(len(names) + 1)), "stranger")
    n = len(names)
    u = rng.normal(size=(n, d))
    kind = rng.integers(3)
    if kind == 0:
        return TrackedBearings(1.0, tuple(names), u)  # no rates, no lags
    rates, sigma = rng.normal(size=(n, d)), rng.uniform(0.01, 0.1, n)
    return TrackedBearings(1.0, tuple(names), u, rates, sigma,
                           rng.uniform(0.0, 1.0, n) if kind == 2 else None)


@pytest.mark.parametrize("d", [2, 3])
def test_tracked_rows_is_mission_rows_layout(d: int) -> None:
    rng = np.random.default_rng(d)
    ids = tuple(f"L{i}" for i in range(7))
    index = {lid: n for n, lid in enumerate(ids)}
    for _ in range(300):
        tracked = _random_tracked(rng, ids, d)
        rows = tracked_rows(tracked, index)
        u, rates, sigma, lag, mask = mission_rows(tracked, index, d)
        assert [row[0] for row in rows] == list(np.flatnonzero(mask))
        for n, un, rn, sn, ln in rows:
            pad = [0.0] * (3 - d)
            assert list(un) == u[n].tolist() + pad
            assert list(rn) == rates[n].tolist() + pad
            assert sn == sigma[n] or (math.isinf(sn) and math.isinf(sigma[n]))
            assert ln == lag[n] or (math.isinf(ln) and math.isinf(lag[n]))


def test_the_memo_answers_only_the_same_output_and_index() -> None:
    ids = ("A", "B", "C")
    index = {lid: n for n, lid in enumerate(ids)}
    u = np.eye(3)
    one = TrackedBearings(1.0, ("C", "A"), u[:2])
    rows = tracked_rows(one, index)
    assert tracked_rows(one, dict(index)) is rows  # an equal index: the same layout
    assert [r[0] for r in tracked_rows(one, {"C": 0, "A": 1, "B": 2})] == [0, 1]
    twin = TrackedBearings(1.0, ("C", "A"), u[:2] * 0.5)  # equal ids, another object
    assert tracked_rows(twin, index)[0][1] == (0.0, 0.5, 0.0)
