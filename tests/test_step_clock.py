"""StepClock gives the nodes the plant's own sim time of a step, so the graph computes with the in-process numbers."""

from __future__ import annotations

import pytest

from ebrake_common.plant_step import StepClock
from ebrake_sim.plant import LandingConfig


@pytest.mark.parametrize("rate_hz", [1000.0, 200.0, 3000.0])
def test_step_time_is_the_plants_k_dt_to_the_bit(rate_hz):
    clock, dt = StepClock(rate_hz), LandingConfig(rate_hz=rate_hz).dt
    steps = range(0, 20_000, 7)
    assert all(clock.time(k) == k * dt for k in steps)
    # The stamp's seconds are not: some steps differ in the last bit, which moved the commands by ~1e-11 N m.
    stamp_seconds = [clock.stamp_ns(k) * 1e-9 for k in steps]
    assert any(s != k * dt for s, k in zip(stamp_seconds, steps, strict=True))


def test_snap_maps_a_step_stamp_to_its_step_time_and_leaves_others():
    clock = StepClock(1000.0)
    sec, nanosec = divmod(clock.stamp_ns(1234), 1_000_000_000)
    assert clock.snap(sec, nanosec) == 1234 * LandingConfig().dt
    assert clock.snap(1, 234_500_000) == 1 + 1e-9 * 234_500_000  # half-way between two steps: its own seconds
