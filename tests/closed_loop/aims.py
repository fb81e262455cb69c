"""Episodes found with the gimbal aimed at the mean bearing, flown with that aim."""

from __future__ import annotations

import dataclasses

import msgspec

from sim.lockstep.world import World


def mean_aim(world: World) -> World:
    """``world`` with its mission's gimbal aimed at the mean bearing: the harsh start below was
    found with that aim (the mission default until issue 21); with the enclosing aim, the
    default now, the unfiltered field keeps this start in view too (measured: 0 frames out),
    so the start no longer shows what the filter adds."""
    mf = world.mission.file
    mission = dataclasses.replace(world.mission, file=msgspec.structs.replace(
        mf, gimbal=msgspec.structs.replace(mf.gimbal, aim="mean")))
    return dataclasses.replace(world, mission=mission)
