"""Which command the simulator applies (ebrake_sim.command_gate), against the rules docs/sim.md states."""

from __future__ import annotations

import math

import pytest

from ebrake_sim.command_gate import EARLY_STEPS, CommandGate

SESSION = 7
MAX = 8000.0


def _gate(lockstep: bool = True) -> CommandGate:
    return CommandGate(SESSION, lockstep, MAX, (0.0, 0.0))


def test_the_paired_controllers_command_for_the_plants_step_is_applied():
    gate = _gate()
    gate.start_step(5)
    assert gate.offer(5, 5, SESSION, (100.0, 200.0)) is None
    assert gate.answered and gate.valid == (100.0, 200.0)
    assert (gate.rejected, gate.stale, gate.foreign) == (0, 0, 0)


def test_a_foreign_command_is_ignored_before_anything_else_and_cannot_take_the_step():
    gate = _gate()
    gate.start_step(5)
    rejection = gate.offer(5, 5, SESSION + 1, (8000.0, 8000.0))
    assert rejection is not None and rejection.field == "session" and rejection.value == SESSION + 1
    assert not gate.answered and gate.valid == (0.0, 0.0) and gate.foreign == 1
    assert gate.offer(5, 5, SESSION, (1.0, 2.0)) is None and gate.valid == (1.0, 2.0)


@pytest.mark.parametrize("torque", [(-1.0, 0.0), (0.0, MAX + 1.0), (math.nan, 0.0), (0.0, math.inf)])
def test_an_out_of_range_torque_is_rejected_and_the_last_valid_command_holds(torque):
    gate = _gate()
    gate.start_step(0)
    gate.offer(0, 0, SESSION, (10.0, 20.0))
    gate.start_step(1)
    rejection = gate.offer(1, 1, SESSION, torque)
    wheel = 0 if not 0.0 <= torque[0] <= MAX else 1
    assert rejection is not None and rejection.field == f"torque[{wheel}]" and rejection.step == 1
    assert "holding the last valid command (10.0, 20.0)" in rejection.why
    assert gate.answered and gate.valid == (10.0, 20.0) and gate.rejected == 1


def test_lockstep_ignores_another_steps_command_as_stale():
    gate = _gate()
    gate.start_step(10)
    for step in (9, 10 + EARLY_STEPS + 1):
        rejection = gate.offer(10, step, SESSION, (1.0, 1.0))
        assert rejection is not None and rejection.field == "step" and rejection.value == step
    assert gate.stale == 2 and not gate.answered
    assert "in the future" in gate.offer(10, 10 + EARLY_STEPS + 1, SESSION, (1.0, 1.0)).why


def test_lockstep_keeps_an_early_command_until_the_plant_reaches_its_step():
    gate = _gate()
    gate.start_step(10)
    assert gate.offer(10, 12, SESSION, (3.0, 4.0)) is None
    assert not gate.answered and gate.stale == 0
    gate.start_step(11)
    assert not gate.answered
    assert gate.start_step(12) is None
    assert gate.answered and gate.valid == (3.0, 4.0) and gate.early_applied == 1
    gate.start_step(13)
    assert not gate.answered and gate.early_applied == 1


def test_early_commands_are_bounded_and_the_first_for_a_step_is_kept():
    gate = _gate()
    gate.start_step(0)
    gate.offer(0, 1, SESSION, (1.0, 1.0))
    gate.offer(0, 1, SESSION, (2.0, 2.0))
    for step in range(2, 2 * EARLY_STEPS):
        gate.offer(0, step, SESSION, (5.0, 5.0))
    gate.start_step(1)
    assert gate.valid == (1.0, 1.0)
    applied = 1
    for step in range(2, 2 * EARLY_STEPS):
        gate.start_step(step)
        applied += gate.answered
    assert applied == EARLY_STEPS == gate.early_applied


def test_an_early_command_passed_by_the_plant_is_dropped():
    gate = _gate()
    gate.start_step(0)
    gate.offer(0, 3, SESSION, (9.0, 9.0))
    gate.start_step(4)
    assert not gate.answered and gate.valid == (0.0, 0.0)


def test_wall_clock_takes_the_newest_command_for_a_step_not_ahead_of_the_plant():
    gate = _gate(lockstep=False)
    assert gate.offer(10, 8, SESSION, (1.0, 1.0)) is None
    assert gate.offer(10, 10, SESSION, (2.0, 2.0)) is None and gate.valid == (2.0, 2.0)
    assert gate.offer(10, 9, SESSION, (3.0, 3.0)).why.startswith("stale")
    assert gate.offer(10, 11, SESSION, (4.0, 4.0)).why.startswith("in the future")
    assert gate.valid == (2.0, 2.0) and gate.stale == 2
