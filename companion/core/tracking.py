"""The tracker factory: the mission's ``tracker`` section -> one of the two engines.

Both engines run the one filter of :mod:`companion.core.tracker`:
:class:`companion.core.tracker.BearingTracker` (``filterpy``) and
:class:`companion.core.stacked_tracker.StackedBearingTracker` (``stacked``). This
module is the only one that knows both, so neither engine imports the other's module
for construction (the stacked engine reuses the filter's constants and parameters).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from companion.core.stacked_tracker import StackedBearingTracker
from companion.core.tracker import BearingTracker
from companion.core.types import BearingFrame, TrackedBearings


class TrackerSettings(Protocol):
    """What the tracker reads of the mission's ``tracker`` section (``TrackerConfig``)."""

    @property
    def noise_deg(self) -> float: ...

    @property
    def hold_s(self) -> float: ...

    @property
    def engine(self) -> str: ...


class Tracker(Protocol):
    """What both engines offer (:class:`BearingTracker`, ``StackedBearingTracker``)."""

    landmark_ids: tuple[str, ...]
    gated_out: int
    last_accepted: int
    lag_s: float

    def update(self, frame: BearingFrame, received_s: float | None = None) -> None: ...

    def usable_ids(self, control_time_s: float) -> tuple[str, ...]: ...

    def estimate(self, control_time_s: float) -> TrackedBearings: ...

    def reset(self) -> None: ...


def make_tracker(
    landmark_ids: Sequence[str], noise_deg: float, hold_s: float, engine: str = "stacked"
) -> Tracker:
    """The mission's tracker: ``engine`` ``stacked`` (the default,
    :class:`companion.core.stacked_tracker.StackedBearingTracker`) or ``filterpy``
    (:class:`BearingTracker`, which imports filterpy and SciPy when built)."""
    if engine == "stacked":
        return StackedBearingTracker(landmark_ids, noise_deg=noise_deg, hold_s=hold_s)
    if engine != "filterpy":
        raise ValueError(f"unknown tracker engine {engine!r} (filterpy or stacked)")
    return BearingTracker(landmark_ids, noise_deg=noise_deg, hold_s=hold_s)


def tracker_from_config(landmark_ids: Sequence[str], config: TrackerSettings) -> Tracker:
    """The tracker the mission's ``tracker`` section configures (noise, hold, engine)."""
    return make_tracker(landmark_ids, config.noise_deg, config.hold_s, config.engine)
