"""How the estimator pairs each step's two measurements (ebrake_estimator.step_pairing), against its stated rules."""

from __future__ import annotations

import math

from ebrake_estimator.step_pairing import MAX_OPEN_STEPS, MOVED_ON_STEPS, StepPairing

SPEED, WHEELS = "/ground_speed", "/wheel_states"
RATES, TORQUES = (80.0, 81.0), (1000.0, 1100.0)


def _pairing() -> StepPairing:
    return StepPairing((SPEED, WHEELS))


def _speed(p: StepPairing, k: int, v: float = 60.0) -> None:
    p.take(SPEED, k, k / 1000.0)[0] = v


def _wheels(p: StepPairing, k: int) -> None:
    p.take(WHEELS, k, k / 1000.0)[1] = (RATES, TORQUES)


def test_a_step_is_fed_once_both_parts_came_in_either_order():
    p = _pairing()
    _wheels(p, 0)
    assert list(p.ready()) == []
    _speed(p, 0, 61.5)
    (m,) = p.ready()
    assert (m.step, m.time, m.speed, m.wheel_rates, m.torques) == (0, 0.0, 61.5, RATES, TORQUES)
    assert (p.fed, p.last_fed, p.open) == (1, 0, {})


def test_steps_are_fed_in_step_order():
    p = _pairing()
    for k in (0, 1, 2):
        _speed(p, k)
    for k in (0, 1, 2):
        _wheels(p, k)
    assert [m.step for m in p.ready()] == [0, 1, 2]


def test_a_part_is_lost_once_its_own_topic_delivered_a_later_step():
    p = _pairing()
    _speed(p, 0)
    _wheels(p, 1)  # step 0's wheels never came, and their topic has moved on: step 0 goes, step 1 waits
    (m,) = p.ready()
    assert m.step == 0 and m.speed == 60.0 and all(math.isnan(x) for x in (*m.wheel_rates, *m.torques))
    _speed(p, 1)
    assert [m.step for m in p.ready()] == [1]


def test_a_step_is_fed_with_nan_once_the_topics_moved_on_far_enough():
    p = _pairing()
    _speed(p, 0)
    _speed(p, MOVED_ON_STEPS - 1)
    assert list(p.ready()) == []
    _speed(p, MOVED_ON_STEPS)
    (m,) = p.ready()
    assert m.step == 0 and math.isnan(m.wheel_rates[0])


def test_the_oldest_step_is_fed_when_too_many_wait():
    p = _pairing()
    for k in range(MAX_OPEN_STEPS + 1):
        p.part(k, k / 1000.0)[0] = 60.0  # opened without moving the topic on (no lost or moved-on rule applies)
    (m,) = p.ready()
    assert m.step == 0 and len(p.open) == MAX_OPEN_STEPS


def test_a_fed_step_is_not_fed_again_and_a_bad_stamp_fills_only_a_plausible_step():
    p = _pairing()
    _speed(p, 0)
    _wheels(p, 0)
    list(p.ready())
    assert p.already_fed(0) and not p.already_fed(1)
    assert p.takes_bad_stamp(SPEED, 1)  # the topic's next step
    assert not p.takes_bad_stamp(SPEED, 5)  # a jump: the stamp cannot be trusted to open it
    assert not p.takes_bad_stamp(SPEED, 0)  # fed already
    _wheels(p, 3)
    assert p.takes_bad_stamp(SPEED, 3)  # open
