"""Names of the controller's input topics: they key its step logic, its status text and its /diagnostics."""

from __future__ import annotations

SPEED = "/ground_speed"
WHEELS = "/wheel_states"
ESTIMATES = "/friction_estimate"
CLOCK = "/clock"
TRUTH = "/ground_truth"
MEASUREMENTS = (SPEED, WHEELS)
"""The two measurement topics every step needs."""
