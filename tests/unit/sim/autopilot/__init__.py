"""Tests of sim.autopilot."""
