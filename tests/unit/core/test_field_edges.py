"""companion/core/field.py at its edges (found by a mutation run, docs/testing.md):
``navigation_field`` is the field of one set of bearings, shape (k, d) (its docstring);
a batch, even of one, is ``navigation_field_batch``'s and is refused up front with the
ValueError the docstring names (the mutant let it through to a TypeError deep inside)."""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.field import navigation_field

U = np.eye(3)[:2]  # two unit bearings, 90 deg apart


@pytest.mark.parametrize("batch", [1, 2])
def test_navigation_field_refuses_a_batch_of_bearing_sets(batch: int) -> None:
    u = np.broadcast_to(U, (batch, 2, 3))
    with pytest.raises(ValueError, match=r"shape \(k, d\)"):
        navigation_field(u, u, 0.1)


def test_navigation_field_refuses_a_single_bearing_vector() -> None:
    with pytest.raises(ValueError, match=r"shape \(k, d\)"):
        navigation_field(U[0], U[0], 0.1)
