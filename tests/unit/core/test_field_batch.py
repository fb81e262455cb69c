"""navigation_field_batch (companion/core/field.py): the field of many episodes at once, each
on the landmarks its mask keeps, against a loop transcription of CONTRACT section 7.

``reference`` below is written from the contract and the FieldValue docstring (loops over the
masked rows and their pairs, no numpy reductions), with the extensions the module documents:
the tangential gain c_t in g_t = min(1, c_t sqrt(1 - v.v*)), and the degenerate cases (v
undefined -> 0, no valid pair -> delta_min = delta_range = 0 and no normal term, fewer than
two rows -> widest angle 0). Batches of 5 and of 40 episodes take both paths of
companion/core/batchops.py; per-episode and shared constants and home bearings are both
used.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from companion.core.field import navigation_field, navigation_field_batch, pair_indices

COINCIDENT = 1.0 - 1e-12
TINY = 1e-12
TERMS = ("f", "f_t", "f_n", "v", "v_star", "delta_min", "delta_range", "g_t", "g_n", "s",
         "delta_abs_max", "max_pair_angle_rad", "deltas", "valid", "has_pair", "pair")


def h_of(terminal: str) -> Any:
    def paper(x: float, eps: float) -> float:
        if x <= 0:
            return 0.0
        if x >= eps:
            return 1.0
        return 3 * x**2 / eps**2 - 2 * x**3 / eps**3

    def linear(x: float, eps: float) -> float:
        return min(1.0, max(0.0, x / eps))

    return paper if terminal == "paper" else linear


def unit_or_zero(x: np.ndarray) -> np.ndarray:
    n = math.sqrt(sum(float(c) ** 2 for c in x))
    return x / n if n > TINY else np.zeros_like(x)


def reference(u: np.ndarray, u_star: np.ndarray, rows: list[int], eps: float, terminal: str,
              proxy: str, margin: float, gain: float) -> dict[str, Any]:
    """The field of the landmarks ``rows`` of one episode (k rows in all)."""
    k, d = u.shape
    h = h_of(terminal)
    v = unit_or_zero(sum((u[r] for r in rows), np.zeros(d)))
    v_star = unit_or_zero(sum((u_star[r] for r in rows), np.zeros(d)))
    c = float(v @ v_star)
    f_t = -(v_star - v * c) if np.any(v) else np.zeros(d)
    pi, pj = pair_indices(k)
    deltas = np.zeros(len(pi))
    valid = np.zeros(len(pi), dtype=bool)
    best, delta_min = None, math.inf
    widest = 0.0
    for n, (i, j) in enumerate(zip(pi, pj, strict=True)):
        if i not in rows or j not in rows:
            continue
        widest = max(widest, math.acos(max(-1.0, min(1.0, float(u[i] @ u[j])))))
        if u_star[i] @ u_star[j] >= COINCIDENT:
            continue
        valid[n] = True
        deltas[n] = u[i] @ u[j] - u_star[i] @ u_star[j]
        if deltas[n] < delta_min:
            best, delta_min = (int(i), int(j)), float(deltas[n])
    if best is None:
        delta_min, delta_range, delta_abs_max = 0.0, 0.0, 0.0
    else:
        chosen = [float(x) for x in deltas[valid]]
        delta_range = delta_min if proxy == "min" else sum(chosen) / len(chosen)
        delta_abs_max = max(abs(x) for x in chosen)
    if delta_min >= -margin:
        s = max(0.0, c) * float(np.sign(delta_range)) * h(abs(delta_range), eps)
    else:
        s = -h(-(delta_min + margin), eps)
    g_t = min(1.0, gain * math.sqrt(max(0.0, 1.0 - c)))
    return {"f": g_t * unit_or_zero(f_t) + s * v, "f_t": f_t, "f_n": np.sign(delta_min) * v,
            "v": v, "v_star": v_star, "delta_min": delta_min, "delta_range": delta_range,
            "g_t": g_t, "g_n": abs(s), "s": s, "delta_abs_max": delta_abs_max,
            "max_pair_angle_rad": widest, "deltas": deltas, "valid": valid,
            "has_pair": best is not None, "pair": best if best is not None else (-1, -1)}


def random_units(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    x = rng.normal(size=shape)
    out: np.ndarray = x / np.linalg.norm(x, axis=-1, keepdims=True)
    return out


def episodes(n: int, k: int, d: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """u (n, k, d) near u* (n, k, d) (so every branch of s shows), masks (n, k) of every size,
    a pair of coincident home bearings in some episodes."""
    rng = np.random.default_rng(seed)
    u_star = random_units(rng, (n, k, d))
    u = random_units(rng, (n, k, d)) * rng.uniform(0.0, 0.6, (n, 1, 1)) + u_star
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    if k >= 3:
        u_star[::4, 1] = u_star[::4, 0]
    mask = rng.uniform(size=(n, k)) < rng.uniform(0.2, 1.0, (n, 1))
    mask[0] = True
    if n >= 3:
        mask[1] = False
        mask[2] = False
        mask[2, -1] = True
    return u, u_star, mask


def assert_episode(got: Any, b: tuple[int, ...], want: dict[str, Any]) -> None:
    lead = got.f.shape[:-1]
    for name in TERMS:
        full = getattr(got, name)
        # A home shared by the batch gives v* (d,) and the valid pairs (P,): broadcast.
        value = np.broadcast_to(full, lead + np.shape(want[name]))[b]
        if name in ("valid", "has_pair", "pair"):
            np.testing.assert_array_equal(value, want[name], err_msg=name)
        else:
            np.testing.assert_allclose(value, want[name], rtol=0, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("n", [5, 40])
@pytest.mark.parametrize(("k", "d"), [(1, 3), (2, 2), (3, 3), (5, 2), (6, 3)])
@pytest.mark.parametrize(("terminal", "proxy"), [("paper", "min"), ("linear", "mean")])
def test_masked_batch_equals_the_contract_per_episode(n: int, k: int, d: int, terminal: str,
                                                      proxy: str) -> None:
    u, u_star, mask = episodes(n, k, d, seed=10 * k + d + n)
    rng = np.random.default_rng(n + k)
    eps = rng.uniform(0.02, 0.3, n)
    margin = rng.choice([0.0, 0.01, 0.2], n)
    gain = rng.uniform(0.5, 4.0, n)

    got = navigation_field_batch(u, u_star, eps, terminal, proxy, margin,  # type: ignore[arg-type]
                                 tangential_gain=gain, mask=mask)

    for b in range(n):
        rows = [r for r in range(k) if mask[b, r]]
        assert_episode(got, (b,), reference(u[b], u_star[b], rows, eps[b], terminal, proxy,
                                            margin[b], gain[b]))


@pytest.mark.parametrize("n", [5, 40])
@pytest.mark.parametrize("proxy", ["min", "mean"])
def test_unmasked_batch_with_shared_home_and_constants(n: int, proxy: str) -> None:
    u, u_star, _ = episodes(n, 4, 3, seed=n)
    home = u_star[3]  # one home for every episode, no coincident pair

    got = navigation_field_batch(u, home, 0.1, "linear", proxy, 0.01,  # type: ignore[arg-type]
                                 tangential_gain=3.0)

    assert got.f.shape == (n, 3) and got.deltas.shape == (n, 6)
    for b in range(n):
        assert_episode(got, (b,), reference(u[b], home, [0, 1, 2, 3], 0.1, "linear", proxy,
                                            0.01, 3.0))


def test_unmasked_batch_with_coincident_shared_home_bearings() -> None:
    u, u_star, _ = episodes(40, 4, 3, seed=1)
    home = u_star[0]  # episodes[0] has u*_1 = u*_0: pair (0, 1) is not valid

    got = navigation_field_batch(u, home, 0.1, "paper", "mean", 0.0)

    assert got.valid.shape == (40, 6) and not got.valid[:, 0].any()
    for b in range(40):
        assert_episode(got, (b,), reference(u[b], home, [0, 1, 2, 3], 0.1, "paper", "mean",
                                            0.0, 1.0))


def test_two_leading_axes() -> None:
    u, u_star, mask = episodes(40, 4, 2, seed=7)

    got = navigation_field_batch(u.reshape(4, 10, 4, 2), u_star.reshape(4, 10, 4, 2), 0.05,
                                 mask=mask.reshape(4, 10, 4))

    assert got.f.shape == (4, 10, 2) and got.pair.shape == (4, 10, 2)
    for b in range(40):
        rows = [r for r in range(4) if mask[b, r]]
        assert_episode(got, divmod(b, 10), reference(u[b], u_star[b], rows, 0.05, "paper",
                                                     "min", 0.0, 1.0))


@pytest.mark.parametrize("gain", [0.5, 2.0, 3.0])
def test_scalar_field_with_a_tangential_gain_equals_the_contract(gain: float) -> None:
    u, u_star, _ = episodes(6, 4, 3, seed=3)
    for b in range(6):
        got = navigation_field(u[b], u_star[b], 0.1, "linear", "mean", 0.01, tangential_gain=gain)
        want = reference(u[b], u_star[b], [0, 1, 2, 3], 0.1, "linear", "mean", 0.01, gain)
        for name in ("f", "g_t", "s", "delta_range", "delta_abs_max", "max_pair_angle_rad"):
            np.testing.assert_allclose(getattr(got, name), want[name], rtol=0, atol=1e-12,
                                       err_msg=name)
        assert got.pair == want["pair"]
        np.testing.assert_allclose(got.deltas, want["deltas"][want["valid"]], atol=1e-12)


def test_a_masked_evaluation_rounds_as_the_rows_alone() -> None:
    """The docstring's promise: bitwise the field of the masked rows passed alone."""
    u, u_star, mask = episodes(40, 5, 3, seed=11)

    got = navigation_field_batch(u, u_star, 0.07, "linear", "mean", 0.01, tangential_gain=2.0,
                                 mask=mask)

    for b in range(40):
        rows = [r for r in range(5) if mask[b, r]]
        if len(rows) < 1:
            continue
        alone = navigation_field(u[b, rows], u_star[b, rows], 0.07, "linear", "mean", 0.01,
                                 tangential_gain=2.0)
        for name in ("f", "v", "v_star", "delta_min", "delta_range", "s", "g_t"):
            assert np.array_equal(getattr(got, name)[b], getattr(alone, name)), name


def test_angle_to_home_and_g_n_of_a_batch() -> None:
    u, u_star, mask = episodes(5, 3, 3, seed=2)

    got = navigation_field_batch(u, u_star, 0.05, mask=mask)

    for b in range(5):
        c = float(got.v[b] @ got.v_star[b])
        assert got.angle_to_home_rad[b] == pytest.approx(math.acos(max(-1.0, min(1.0, c))),
                                                         abs=1e-12)
        assert got.g_n[b] == abs(got.s[b])


@pytest.mark.parametrize(("kwargs", "reason"), [
    ({"eps": np.array([0.1, 0.0])}, r"^eps must be positive, got \[0\.1 0\. \]$"),
    ({"eps": -1}, r"^eps must be positive, got -1$"),
    ({"guard_margin": np.array([0.0, -0.01])}, r"^guard_margin must be >= 0, got "),
    ({"guard_margin": -0.5}, r"^guard_margin must be >= 0, got -0\.5$"),
    ({"tangential_gain": np.array([1.0, 0.0])}, r"^tangential_gain must be positive, got "),
    ({"terminal": "cubic"}, r"^terminal must be 'paper' or 'linear', got 'cubic'$"),
    ({"range_proxy": "max"}, r"^range_proxy must be 'min' or 'mean', got 'max'$"),
])
def test_batch_rejects_bad_constants(kwargs: dict[str, Any], reason: str) -> None:
    u, u_star, _ = episodes(2, 3, 3, seed=0)
    args: dict[str, Any] = {"eps": np.array([0.1, 0.1]), "guard_margin": 0.0,
                            "tangential_gain": 1.0, "terminal": "paper", "range_proxy": "min"}
    args.update(kwargs)

    with pytest.raises(ValueError, match=reason):
        navigation_field_batch(u, u_star, args["eps"], args["terminal"], args["range_proxy"],
                               args["guard_margin"], tangential_gain=args["tangential_gain"])


def test_batch_accepts_a_zero_margin_array_and_integer_constants() -> None:
    u, u_star, _ = episodes(2, 3, 3, seed=0)

    got = navigation_field_batch(u, u_star, 1, "paper", "min", np.zeros(2), tangential_gain=2)

    for b in range(2):
        assert_episode(got, (b,), reference(u[b], u_star[b], [0, 1, 2], 1.0, "paper", "min",
                                            0.0, 2.0))


@pytest.mark.parametrize(("u_shape", "star_shape"), [
    ((3,), (3,)), ((2, 3, 3), (2, 4, 3)), ((2, 3, 4), (2, 3, 4)), ((2, 0, 3), (2, 0, 3)),
    ((2, 3, 3), (3, 2)),
])
def test_batch_rejects_bad_shapes(u_shape: tuple[int, ...], star_shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match=r"^u and u_star must both have shape \(\.\.\., k, d\)"):
        navigation_field_batch(np.ones(u_shape), np.ones(star_shape), 0.1)


def test_batch_rejects_a_non_finite_bearing_even_under_the_mask() -> None:
    u, u_star, mask = episodes(5, 3, 3, seed=0)
    u[3, 1] = np.nan
    mask[3] = True
    home = u_star.copy()
    home[4, 2] = np.inf
    mask[4] = True

    with pytest.raises(ValueError, match=r"^bearings must be finite$"):
        navigation_field_batch(u, u_star, 0.1, mask=mask)
    with pytest.raises(ValueError, match=r"^bearings must be finite$"):
        navigation_field_batch(np.nan_to_num(u), home, 0.1, mask=mask)
    with pytest.raises(ValueError, match=r"^bearings must be finite$"):
        navigation_field_batch(u, u_star, 0.1)
