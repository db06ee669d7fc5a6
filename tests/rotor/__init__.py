"""Tests of sim.rotor (mirrors sim/rotor/)."""
