"""The random streams of one lockstep episode: one Generator per purpose, from its seed.

Every random number an episode uses comes from one of these streams, each
spawned from the episode's seed (``numpy.random.SeedSequence(seed)``'s child
number ``index``, :data:`STREAM_INDEX`), and each purpose draws a fixed shape
per event (a control tick, a physics substep, a camera frame). So the scalar
engine (:func:`sim.lockstep.engine.run_episode`), drawing as it goes, and the
batched engine (:mod:`sim.lockstep.batched`), drawing each stream ahead in
blocks for many episodes, use exactly the same numbers.

A new purpose takes the next index; the existing streams do not change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.camera.bearing_camera import CameraStreams

STREAM_INDEX = {"gust": 1, "camera": 2}
"""Child number of each purpose in the episode seed's SeedSequence (append only; 0 was the
reported velocity's noise before issue 10 moved it into the vehicle's error stream)."""


def stream(seed: int, purpose: str) -> np.random.Generator:
    """The Generator of ``purpose`` for the episode of ``seed``."""
    child = np.random.SeedSequence(seed, spawn_key=(STREAM_INDEX[purpose],))
    return np.random.Generator(np.random.PCG64(child))


@dataclass(frozen=True)
class EpisodeStreams:
    """One episode's streams.

    Attributes
    ----------
    vehicle
        The autopilot's errors (:func:`sim.lockstep.world.vehicle_model`, issue 10):
        ``default_rng([seed, 1])``, first the bias and offset directions (when given as
        magnitudes), then per control tick the report's white noise
        ``normal(0, velocity_noise, d)`` (when > 0) and per physics substep the bias
        walk's ``normal(size=d)`` (when its sigma > 0), in that order.
    gust
        The gust's innovations: ``normal(size=d)`` per physics substep (when ``gust`` > 0).
    camera
        The camera's four streams (:class:`sim.camera.bearing_camera.CameraStreams`).
    """

    vehicle: np.random.Generator
    gust: np.random.Generator
    camera: CameraStreams

    @classmethod
    def from_seed(cls, seed: int) -> EpisodeStreams:
        return cls(vehicle=np.random.default_rng([seed, 1]), gust=stream(seed, "gust"),
                   camera=CameraStreams.spawn(stream(seed, "camera")))
