"""The two measurement topics of each plant step, paired for the estimator and handed on in step order.

``/ground_speed`` and ``/wheel_states`` of a step arrive separately; a step is fed once both parts
are there, or once a missing part can no longer come (sensor loss): its own topic delivered a later
step, the topics moved ``MOVED_ON_STEPS`` past it, or more than ``MAX_OPEN_STEPS`` steps wait. The
missing part is then NaN, so the estimator's ticks go on (late) and its estimates turn STALE instead
of stopping.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

from ebrake_common.measurement import Measurement

MOVED_ON_STEPS = 50
"""A step still missing a measurement when a topic is this many steps further is fed with the part as NaN.

Well above the 10 steps by which the simulator may run ahead between two estimator ticks (the node's
waiter hands messages over topic by topic, so one topic can be that far ahead within a batch)."""
MAX_OPEN_STEPS = 200
"""Steps kept waiting for their second measurement; beyond, the oldest is fed with the missing part as NaN."""
_NAN_PAIR = (math.nan, math.nan)


class StepPairing:
    """Open steps (step -> [speed, (rates, torques), time], a part None until its message came), fed in order.

    Parameters
    ----------
    topics : sequence of str
        The speed topic, then the wheel topic.
    """

    def __init__(self, topics: Sequence[str]) -> None:
        self.speed_topic, self.wheel_topic = topics
        self.open: dict[int, list] = {}
        self.last = dict.fromkeys(topics, -1)
        """Newest step taken per topic."""
        self.last_fed = -1
        self.fed = 0
        """Steps handed on so far."""

    def takes_bad_stamp(self, topic: str, k: int) -> bool:
        """Whether a message of step ``k`` with a wrong stamp still fills its part (as NaN): its step is plausible."""
        return k in self.open or (k == self.last[topic] + 1 and k > self.last_fed)

    def already_fed(self, k: int) -> bool:
        """Whether step ``k`` was fed already (with a part missing): feeding it again would repeat its tick."""
        return k <= self.last_fed and k not in self.open

    def part(self, k: int, time: float) -> list:
        """The open step ``k`` (sim time ``time``, s), opened if needed."""
        part = self.open.get(k)
        if part is None:
            part = self.open[k] = [None, None, time]
        return part

    def take(self, topic: str, k: int, time: float) -> list:
        """The open step ``k`` that a message of ``topic`` in sequence fills; it is the topic's newest step."""
        self.last[topic] = k
        return self.part(k, time)

    def ready(self) -> Iterator[Measurement]:
        """The steps that can be fed now, oldest first, each removed from the open steps as it is handed on.

        Each topic delivers in order, so a part is lost once its own topic delivered a later step.
        """
        open_steps = self.open
        while open_steps:
            k = min(open_steps)
            speed, wheels, stamp = open_steps[k]
            if speed is None or wheels is None:
                last_speed, last_wheels = self.last[self.speed_topic], self.last[self.wheel_topic]
                lost = (speed is not None or last_speed > k) and (wheels is not None or last_wheels > k)
                moved_on = max(last_speed, last_wheels) >= k + MOVED_ON_STEPS
                if not (lost or moved_on or len(open_steps) > MAX_OPEN_STEPS):
                    return
            del open_steps[k]
            rates, torques = wheels if wheels is not None else (_NAN_PAIR, _NAN_PAIR)
            self.fed += 1
            self.last_fed = k
            yield Measurement(
                step=k, time=stamp, speed=math.nan if speed is None else speed, wheel_rates=rates, torques=torques
            )
