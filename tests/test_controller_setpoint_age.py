"""The staleness limit of the set-point gate is exact in steps, whatever the floating-point sim times do."""

from ebrake_controller.interfaces import STATUS_OK, SlipEstimate
from ebrake_controller.setpoint import estimate_problem

DT = 0.001
MAX_AGE = 0.05
AGE_STEPS = 50
"""MAX_AGE in plant steps at 1 kHz (controller.yaml: max_estimate_age 0.05 s)."""


def estimate_at(step: int) -> SlipEstimate:
    return SlipEstimate(step, step * DT, 0, 0.12, 0.002, 0.002 / 0.12, STATUS_OK)


def test_an_estimate_exactly_max_age_old_is_used_and_one_step_older_is_stale() -> None:
    # Sim times are k dt in floating point: (k + 50) dt - k dt lands either side of 0.05 (about 40 % above).
    for k in range(0, 100_000, 7):
        assert estimate_problem(estimate_at(k), (k + AGE_STEPS) * DT, MAX_AGE) is None, k
        problem = estimate_problem(estimate_at(k), (k + AGE_STEPS + 1) * DT, MAX_AGE)
        assert problem is not None and problem.startswith("estimate stale"), k


def test_an_estimate_of_the_same_step_is_never_from_the_future() -> None:
    for k in range(0, 100_000, 7):
        assert estimate_problem(estimate_at(k), k * DT, MAX_AGE) is None, k
        problem = estimate_problem(estimate_at(k + 1), k * DT, MAX_AGE)
        assert problem is not None and "future" in problem, k
