"""Oracle policy: the true optimal slip of the plant steps not yet answered, from ``/ground_truth``.

Nothing authenticates ``/ground_truth``, so the buffer holds only what a plant can have sent: a
step not yet answered, within the plant's reach, at most ``capacity`` steps of it, each a
finite slip in (0, 1) per wheel (docs/faults.md, row 13). The stamp is checked by the caller.
"""

from __future__ import annotations

from ebrake_common.step_reach import StepReach

TRUTH_AHEAD_STEPS = 100
"""Most steps of ground truth held before they are answered (bounds the memory a forged stream can take)."""


class TruthBuffer:
    """Steps' true optimal slips (left, right), held until the step is answered; read as a mapping step -> slips.

    Parameters
    ----------
    reach : StepReach
        The plant's reach since the newest answered step: a step beyond it is forged.
    capacity : int
        Most steps held (>= 1).
    """

    def __init__(self, reach: StepReach, capacity: int = TRUTH_AHEAD_STEPS) -> None:
        if capacity < 1:
            raise ValueError(f"TruthBuffer.capacity must be >= 1, got {capacity!r}")
        self._reach = reach
        self._capacity = capacity
        self._held: dict[int, tuple[float, float]] = {}

    def __len__(self) -> int:
        return len(self._held)

    def __contains__(self, step: object) -> bool:
        return step in self._held

    def __getitem__(self, step: int) -> tuple[float, float]:
        return self._held[step]

    def offer(self, step: int, slip: tuple[float, float], answered: int) -> tuple[str, object, str] | None:
        """Hold ``slip`` for ``step``, or say why not: (field, value, reason), None if held.

        When the buffer is full, a step nearer than the furthest one held evicts that one (the
        steps answered next are the nearest); a step further than all of them is refused. The
        eviction comes before the slips are checked, so an out-of-range slip can still evict.

        Parameters
        ----------
        step : int
            Plant step of the message.
        slip : (float, float)
            True optimal slip of the left and right wheel, 1.
        answered : int
            Newest step already answered (-1: none).
        """
        held = self._held
        why = None
        if step <= answered:
            why = f"late: step {answered} already answered"
        elif (beyond := self._reach.problem(step)) is not None:
            why = beyond
        elif len(held) >= self._capacity and step not in held:
            furthest = max(held)
            if step > furthest:
                why = f"{len(held)} steps of truth already waiting: history full"
            else:
                del held[furthest]
        if why is not None:
            return "step", step, why
        for i in (0, 1):
            if not 0.0 < slip[i] < 1.0:  # also True for NaN
                return f"optimal_slip[{i}]", slip[i], "not a finite slip in (0, 1)"
        held[step] = slip
        return None

    def take(self, step: int) -> tuple[float, float] | None:
        """The slips of ``step`` (None if none came), dropping it and every older step."""
        held = self._held
        slip = held.pop(step, None)
        for old in [s for s in held if s < step]:
            del held[old]
        return slip
