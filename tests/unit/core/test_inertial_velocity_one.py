"""One vehicle's inertial velocity filter (companion.core.inertial_velocity_one, the class's
one-vehicle path) computes bitwise what the batched code computes for that vehicle.

The reference is the batched code itself, run on the same one-vehicle filter
(``one_vehicle_path = False``): both filters get the same random calls (steps with regular,
irregular, repeated, backward and too long intervals; bearings near and away from home, with
random masks and noisy, missing, negative or uncertain inverse ranges; commands sent or not;
resets) and every state and output is compared byte for byte (signed zeros and NaN
included). Equality to the bit, not a tolerance: the one-vehicle path makes the same IEEE
operations in the same order and the same numpy calls for the products and solves."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.inertial_velocity import (
    InertialParams,
    InertialVelocity,
    process_noise,
    transition,
)
from companion.core.inertial_velocity_one import (
    clipped_cosines,
    kron_eye,
    mean_rho,
    predict_matrices,
    predict_matrices_fast,
)

STATE = ("x", "p", "on", "measured", "blind_s", "cmd", "cmd_known", "accel", "last_t_s")
COUNTS: dict[str, int] = {}
"""How often the calls reached each branch (checked by the last test)."""


def same(a: object, b: object) -> bool:
    """Equal to the bit: shape, dtype and bytes."""
    x, y = np.asarray(a), np.asarray(b)
    return x.shape == y.shape and x.dtype == y.dtype and x.tobytes() == y.tobytes()


def assert_same_state(fast: InertialVelocity, ref: InertialVelocity, where: str) -> None:
    for name in STATE:
        assert same(getattr(fast, name), getattr(ref, name)), f"{name} after {where}"


def scene(rng: np.random.Generator, k: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Landmarks 5-30 m from home (rows, NED m, the test's own), their home bearings."""
    pos = rng.normal(size=(k, d))
    pos *= rng.uniform(5.0, 30.0, size=(k, 1)) / np.linalg.norm(pos, axis=1, keepdims=True)
    return pos, pos / np.linalg.norm(pos, axis=1, keepdims=True)


def run(seed: int, d: int, k: int, lag_s: float, drag: float, min_landmarks: int,
        n_calls: int, per_vehicle_sigma: bool, calm: bool = False) -> None:
    """``n_calls`` random calls on both filters, compared after each (module docstring);
    ``calm``: fewer resets, unsent commands and odd intervals, so the filter runs for long."""
    rng = np.random.default_rng(seed)
    odds = (0.002, 0.995, [0.02]) if calm else (0.05, 0.9, [0.02, 0.02, 0.02])
    params = InertialParams(source="bearings_inertial", drag_per_s=drag, lag_s=lag_s,
                            bearing_sigma_rad=math.radians(
                                0.05 if calm else float(rng.uniform(0.1, 2.0))),
                            max_angle_rad=math.radians(float(rng.choice([1.0, 6.0, 30.0]))),
                            min_landmarks=min_landmarks)
    pos, home = scene(rng, k, d)
    sigma = float(rng.uniform(0.001, 0.03)) if per_vehicle_sigma else None
    fast = InertialVelocity(params, home, sigma_rad=None if sigma is None else np.asarray(sigma))
    ref = InertialVelocity(params, home, sigma_rad=None if sigma is None else np.asarray(sigma))
    ref.one_vehicle_path = False
    t = float(rng.uniform(0.0, 1e4))
    e = rng.normal(scale=0.3, size=d)
    for n in range(n_calls):
        what = rng.random()
        if what < odds[0]:
            fast.reset()
            ref.reset()
            COUNTS["reset"] = COUNTS.get("reset", 0) + 1
        elif what < 0.45:
            sent = bool(rng.random() < odds[1])
            accel = rng.normal(scale=2.0, size=d)
            fast.command(accel if sent else np.zeros(d), sent)
            ref.command(accel if sent else np.zeros(d), sent)
        else:
            t += float(rng.choice([*odds[2], rng.uniform(0.0, 0.05), 0.0, -0.01, 0.3,
                                   rng.uniform(0.0, 0.25)])) if rng.random() < 0.5 or not calm else 0.02
            jump = 0.002 if calm else 0.02
            e = e + rng.normal(scale=0.02, size=d) + (rng.normal(scale=2.0, size=d)
                                                        if rng.random() < jump else 0.0)
            rel = pos - e
            u = rel / np.linalg.norm(rel, axis=1, keepdims=True)
            u = u + rng.normal(scale=1e-4 if calm else float(rng.choice([0.0, 1e-3, 1e-2])),
                               size=u.shape)
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            mask = rng.random(k) < (1.0 if calm else float(rng.choice([1.0, 0.8, 0.4])))
            rho = (1.0 / np.linalg.norm(rel, axis=1)) * float(rng.choice([1.0, 0.5, 2.0]))
            var = (rng.uniform(0.0, 0.3 if calm else 0.8, size=k) * rho) ** 2
            odd = rng.random(k) * (0.9 if calm else 1.0) + (0.05 if calm else 0.0)
            rho = np.where(odd < 0.05, np.nan, np.where(odd < 0.08, -rho, rho))
            var = np.where(odd > 0.95, np.nan, np.where(odd > 0.92, np.inf, var))
            rep = rng.normal(scale=0.5, size=d)
            a = fast.step(t, u, mask, rho, var, rep)
            b = ref.step(t, u, mask, rho, var, rep)
            assert same(a, b), f"velocity at call {n}"
            for key, hit in (("on", bool(fast.on)), ("measured", bool(fast.measured)),
                             ("off", not bool(fast.on))):
                COUNTS[key] = COUNTS.get(key, 0) + hit
            assert same(fast.arrival_velocity(rep), ref.arrival_velocity(rep)), n
            scale = float(rng.uniform(0.1, 1.0))
            assert same(fast.gain_scale(np.asarray(scale), rho, mask, 60.0, 0.02),
                        ref.gain_scale(np.asarray(scale), rho, mask, 60.0, 0.02)), n
            if fast.velocity_sigma() <= 0.1:
                COUNTS["settled"] = COUNTS.get("settled", 0) + 1
        assert_same_state(fast, ref, f"call {n}")
        assert same(fast.velocity_sigma(), ref.velocity_sigma()), n


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), d=st.sampled_from([2, 3]), k=st.integers(1, 16),
       lag_s=st.sampled_from([0.0, 0.15]), drag=st.sampled_from([0.0, 1.0, 2.5]),
       min_landmarks=st.integers(1, 3), per_vehicle_sigma=st.booleans())
def test_the_one_vehicle_path_is_the_batched_code_to_the_bit(
        seed: int, d: int, k: int, lag_s: float, drag: float, min_landmarks: int,
        per_vehicle_sigma: bool) -> None:
    run(seed, d, k, lag_s, drag, min_landmarks, 80, per_vehicle_sigma)


def test_the_random_calls_reach_every_branch() -> None:
    COUNTS.clear()
    for seed in range(2):
        run(seed, 3, 4, 0.15, 1.0, 2, 300, False)
        run(seed, 3, 6, 0.15, 1.0, 2, 900, False, calm=True)
    # the filter ran, measured, stopped, settled, was reset (so start, update, predict,
    # the blind stop and the unsettled arrival velocity were compared above)
    for key in ("on", "measured", "off", "settled", "reset"):
        assert COUNTS.get(key, 0) > 10, (key, COUNTS)


def test_kron_eye_and_the_mean_are_numpy_s() -> None:
    rng = np.random.default_rng(1)
    for shape in ((3, 3), (3, 1), (2, 4)):
        m = rng.normal(size=shape)
        m[0, 0] = -0.0
        for d in (1, 2, 3):
            assert same(kron_eye(m, d), np.kron(m, np.eye(d)))
    for k in (1, 5, 8, 13, 16):
        rho = rng.uniform(0.01, 0.2, size=k)
        have = rng.random(k) < 0.7
        count, mean = mean_rho(have.tolist(), rho.tolist())
        assert count == int(have.sum())
        assert same(mean, np.where(have, rho, 0.0).sum() / max(count, 1))


def test_the_matrices_placed_by_index_are_the_kron_s() -> None:
    rng = np.random.default_rng(2)
    for dt in [0.0, 1e-12, 0.02, *rng.uniform(0.0, 0.3, 20).tolist()]:
        for drag in (0.0, 1.0, 2.5):
            for d in (1, 2, 3):
                f1, g1 = transition(dt, drag)
                args = (f1, g1, process_noise(dt), 4e-4 * dt, d)
                for fast, ref in zip(predict_matrices_fast(*args), predict_matrices(*args),
                                     strict=True):
                    assert same(fast, ref), (dt, drag, d)
    # negative, signed-zero and non-finite entries: the kron's products (-0.0, NaN off the
    # diagonal), so the kron itself
    for bad in (-0.5, -0.0, np.nan, np.inf):
        f1 = np.array([[1.0, bad, 0.1], [0.0, 0.9, 0.2], [0.0, 0.0, 1.0]])
        args = (f1, np.array([0.1, bad, 0.0]), np.eye(3) * 1e-3, 1e-4, 3)
        with np.errstate(invalid="ignore"):  # inf * 0.0 in the kron: NaN, as wanted
            pairs = list(zip(predict_matrices_fast(*args), predict_matrices(*args), strict=True))
        for fast, ref in pairs:
            assert same(fast, ref), bad


def test_the_cosines_are_numpy_s() -> None:
    rng = np.random.default_rng(4)
    for k in (1, 4, 16):
        u = rng.normal(size=(k, 3))
        home = rng.normal(size=(k, 3))
        u[0] = home[0] * 1.5  # a dot product above 1: clipped
        rows = (rng.random(k) < 0.7).tolist()
        want = np.clip((u * home).sum(axis=-1), -1.0, 1.0)[np.array(rows, dtype=bool)]
        assert same(np.array(clipped_cosines(u, home, rows)), want)
