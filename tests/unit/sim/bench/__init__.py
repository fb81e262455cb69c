"""Tests of sim.bench."""
