"""Homing laws for lockstep experiments: the field presets of docs/interfaces.md over a
mission's gains, and :class:`TunedField` for sweeps.

A law is anything with ``step(tracked, velocity) -> HomingStep`` (:class:`Law`); a
:data:`LawFactory` builds one from the mission's :class:`~companion.core.homing.HomingParams`.
Factories here are frozen dataclasses, not closures, so episode specs that carry them
pickle to worker processes. The peers from the literature (ALV, Tron-Daniilidis) live
in :mod:`sim.bench.peers` and are factories of the same shape.

A factory that the batched engine (:mod:`sim.lockstep.batched`) can fly also has
``batch_law(params) -> BatchLaw`` (:class:`Batchable`): the homing constants it flies
with and, for a peer, the homing direction that replaces the field. A factory without
it (a closure in a test) flies in the scalar engine.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Protocol

from companion.core.homing import HomingLaw, HomingParams, HomingStep, IntegralParams
from companion.core.homing_batch import BatchDirection
from companion.core.safety import SafetyParams
from companion.core.types import FloatArray, TrackedBearings


class Law(Protocol):
    """A homing law: bearings + reported velocity -> one step (``gain_scale``: a gain schedule's
    s, :mod:`companion.core.gain_schedule`)."""

    def step(self, tracked: TrackedBearings, velocity_m_s: FloatArray, *,
             gain_scale: float = 1.0) -> HomingStep: ...


_NO_INTEGRAL = IntegralParams(time_s=0.0)

FIELD_PRESETS: dict[str, dict[str, Any]] = {
    "mission": {},
    "paper": {"terminal": "paper", "range_proxy": "min", "guard_margin": 0.0,
              "tangential_gain": 1.0, "integral": _NO_INTEGRAL},
    "robust": {"terminal": "linear", "range_proxy": "mean", "guard_margin": 0.01},
    "robust-no-integral": {"terminal": "linear", "range_proxy": "mean", "guard_margin": 0.01,
                           "integral": _NO_INTEGRAL},
    "robust-classic": {"terminal": "linear", "range_proxy": "mean", "guard_margin": 0.01,
                       "tangential_gain": 1.0, "integral": _NO_INTEGRAL},
    "paper+mean": {"terminal": "paper", "range_proxy": "mean", "guard_margin": 0.0,
                   "tangential_gain": 1.0, "integral": _NO_INTEGRAL},
    "paper+linear": {"terminal": "linear", "range_proxy": "min", "guard_margin": 0.0,
                     "tangential_gain": 1.0, "integral": _NO_INTEGRAL},
    # An ablation, not a law to fly: the robust field without its FOV guard. With m = inf
    # the pull branch of docs/interfaces.md (delta_min >= -m) always holds, which is the
    # field with its repel branch deleted (tests/closed_loop/test_fov_guard.py).
    "robust-noguard": {"terminal": "linear", "range_proxy": "mean", "guard_margin": math.inf},
    # The robust field with the FOV safety filter (issue 13, companion.core.safety) on, with
    # the mission's safety settings: the filtered law of the harsh bench.
    "robust+safety": {"terminal": "linear", "range_proxy": "mean", "guard_margin": 0.01},
    # The robust field with the gimbal aimed at the centre of the smallest cone enclosing the
    # bearings (companion.core.aim) instead of their mean, without and with the filter.
    "robust+enclosing": {"terminal": "linear", "range_proxy": "mean", "guard_margin": 0.01,
                         "aim": "enclosing"},
    "robust+enclosing+safety": {"terminal": "linear", "range_proxy": "mean",
                                "guard_margin": 0.01, "aim": "enclosing"},
    # The same with the gimbal aimed at the mean bearing (the mission default until issue 21
    # made it ``enclosing``): the comparison of the two aims.
    "robust+mean": {"terminal": "linear", "range_proxy": "mean", "guard_margin": 0.01,
                    "aim": "mean"},
    "robust+mean+safety": {"terminal": "linear", "range_proxy": "mean", "guard_margin": 0.01,
                           "aim": "mean"},
    # The robust field with the guard continuous where the pull repels (``field.guard: min``,
    # companion.core.field) and with the general form's switch: the comparison of the two. The
    # other settings fly the mission's ``field.guard`` (as its ``tangential_gain``); with the
    # paper's options (m = 0, the minimum's delta) the two guards are the same field.
    "robust+guard-min": {"terminal": "linear", "range_proxy": "mean", "guard_margin": 0.01,
                         "guard": "min"},
    "robust+guard-switch": {"terminal": "linear", "range_proxy": "mean", "guard_margin": 0.01,
                            "guard": "switch"},
}
"""Named settings of the general form (docs/interfaces.md) over a mission's gains. The paper's
law and its one-option variants have no integral action (the paper's a = f - lambda_0 v);
``robust`` keeps the mission's (on by default); ``robust-no-integral`` drops it (damping on
the raw reported velocity, nothing to cancel its bias); ``robust-classic`` is the robust field
and law as shipped until 2026-12-15 (the paper's g_t, no integral), which stalled against
ArduCopter SITL."""

PRESET_SAFETY: dict[str, bool | None] = {"mission": None, "robust+safety": True,
                                         "robust+enclosing+safety": True,
                                         "robust+mean+safety": True}
"""Whether a preset flies with the safety filter: True (on, the mission's settings), None (as
the mission's ``safety.enabled`` says), False for every preset not listed (the laws as they
are: the filter is a separate stage, compared with and without)."""

LawFactory = Callable[[HomingParams], Law]


@dataclass(frozen=True)
class BatchLaw:
    """How the batched engine flies a law.

    Attributes
    ----------
    params
        The homing constants the law flies with (field options, gains, arrival test).
    direction
        None: the navigation field flies; else the peer's homing direction
        (:data:`companion.core.homing_batch.BatchDirection`) in place of the field.
    name
        What batches are grouped by along with the field options (one law per batch).
    """

    params: HomingParams
    direction: BatchDirection | None = None
    name: str = "field"
    safety: SafetyParams | None = None
    """The safety filter it flies with (filled in by the engine from :func:`safety_for`)."""


class Batchable(Protocol):
    """A law factory the batched engine can fly."""

    def __call__(self, params: HomingParams) -> Law: ...

    def batch_law(self, params: HomingParams) -> BatchLaw: ...


@dataclass(frozen=True)
class TunedField:
    """A law factory for parameter sweeps: a :data:`FIELD_PRESETS` setting with the
    mission's ``accel_gain``, ``damping``, ``max_accel``, ``field.guard_margin`` and
    ``field.tangential_gain`` overridden where given, ``gain_scale`` times the (mission's or
    given) ``accel_gain`` and ``damping_scale`` times the damping, and the safety filter on
    (``safety`` True, with the mission's settings or ``safety_params``), off (False) or as
    the preset says (None, :data:`PRESET_SAFETY`).

    A frozen dataclass rather than a closure, so that specs carrying it pickle to
    :func:`sim.bench.batch.run_many`'s worker processes.
    """

    preset: str = "mission"
    accel_gain: float | None = None
    damping_per_s: float | None = None
    guard_margin: float | None = None
    safety: bool | None = None
    safety_params: SafetyParams | None = None
    tangential_gain: float | None = None
    max_accel_m_s2: float | None = None
    gain_scale: float | None = None
    damping_scale: float | None = None

    def __call__(self, params: HomingParams) -> Law:
        return HomingLaw(self.params(params))

    def safety_for(self, mission: SafetyParams) -> SafetyParams | None:
        """The safety filter this law flies with (None: none), given the mission's settings:
        ``safety_params`` if given, else the mission's, on where ``safety`` (or the preset's
        :data:`PRESET_SAFETY`; None there: as the mission says)."""
        on = self.safety if self.safety is not None else PRESET_SAFETY.get(self.preset, False)
        base = self.safety_params if self.safety_params is not None else mission
        if on is None:
            return base if base.enabled else None
        return replace(base, enabled=True) if on else None

    def params(self, params: HomingParams) -> HomingParams:
        """The mission's constants with this setting's options and gains."""
        gains = {k: v for k, v in (("accel_gain", self.accel_gain),
                                   ("damping_per_s", self.damping_per_s),
                                   ("max_accel_m_s2", self.max_accel_m_s2)) if v is not None}
        if self.gain_scale is not None:
            gains["accel_gain"] = gains.get("accel_gain", params.gains.accel_gain) * self.gain_scale
        if self.damping_scale is not None:
            gains["damping_per_s"] = (gains.get("damping_per_s", params.gains.damping_per_s)
                                      * self.damping_scale)
        options: dict[str, Any] = dict(FIELD_PRESETS[self.preset])
        if self.guard_margin is not None:
            options["guard_margin"] = self.guard_margin
        if self.tangential_gain is not None:
            options["tangential_gain"] = self.tangential_gain
        return replace(params, **options, gains=replace(params.gains, **gains))

    def batch_law(self, params: HomingParams) -> BatchLaw:
        """The field with :meth:`params` (:class:`Batchable`)."""
        return BatchLaw(self.params(params))


def safety_for(law: str | LawFactory, mission: SafetyParams) -> SafetyParams | None:
    """The safety filter ``law`` flies with, given the mission's settings: the factory's
    ``safety_for`` (:class:`TunedField`); a factory without one flies without a filter."""
    choose = getattr(resolve_law(law), "safety_for", None)
    if choose is None:
        return None
    out: SafetyParams | None = choose(mission)
    return out


def field_law(preset: str) -> LawFactory:
    """A factory for the navigation-field law with one of :data:`FIELD_PRESETS`.

    Raises
    ------
    KeyError
        ``preset`` is not a :data:`FIELD_PRESETS` name.
    """
    if preset not in FIELD_PRESETS:
        raise KeyError(f"unknown field preset {preset!r}; known: {', '.join(FIELD_PRESETS)}")
    return TunedField(preset)


def resolve_law(law: str | LawFactory) -> LawFactory:
    """A factory from a :data:`FIELD_PRESETS` name, or the factory itself."""
    return field_law(law) if isinstance(law, str) else law
