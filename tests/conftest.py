"""Shared fixtures: free loopback ports (CONTRACT section 9), repo paths."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest
from hypothesis import settings

if os.environ.get("HOMING_MUTATION"):
    # `make mutate`: mutmut's trampolines slow every call, so a deadline would count a slow
    # mutant as killed; derandomised so that a mutant's verdict is the same from run to run.
    settings.register_profile("mutation", deadline=None, derandomize=True, database=None)
    settings.load_profile("mutation")

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"

PERFECT_VEHICLE: dict[str, float] = {"velocity_noise": 0.0, "velocity_bias_m_s": 0.0,
                                     "velocity_bias_walk_m_s": 0.0, "accel_scale": 1.0,
                                     "accel_offset_m_s2": 0.0}
"""World ``vehicle`` keys for an ideal estimate and actuation: tests of rules, not of the
error model (which the shipped worlds carry at SITL-like values)."""


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port on 127.0.0.1 that is free right now (UDP by default, TCP with SOCK_STREAM)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@pytest.fixture
def udp_port() -> int:
    return free_port(socket.SOCK_DGRAM)


@pytest.fixture
def tcp_port() -> int:
    return free_port(socket.SOCK_STREAM)
