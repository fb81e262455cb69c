"""Tests of sim.camera."""
