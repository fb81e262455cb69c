"""Tests of sim.lockstep."""
