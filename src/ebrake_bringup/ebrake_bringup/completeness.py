"""What a bag lacks of what the simulator published: per topic, how many messages and at which steps (no rclpy).

The simulator's final ``SimStatus`` lists, per topic, how many messages it published over the roll
(``published``) and how often (``every``): one message at steps 0, every, 2 every, ... below the last
step K, and one at K. A recording of the whole roll holds exactly those messages; this module compares
a bag with them and names what is missing (topic, count, step ranges), so that a loss is reported
instead of passing for a shorter roll.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ebrake_bringup.bag import acknowledged_counts, read_bag


@dataclass(frozen=True)
class TopicLoss:
    """Messages of one topic that the simulator published and the bag does not hold.

    Parameters
    ----------
    topic : str
        The topic.
    published : int
        Messages the simulator published on it over the roll, 1.
    missing : int
        How many of them the bag lacks, 1 (> 0).
    steps : tuple of (int, int)
        First and last plant step of every run of consecutive messages the bag lacks (both
        included); empty when the steps cannot be told (the bag's messages do not fit the
        published schedule).
    """

    topic: str
    published: int
    missing: int
    steps: tuple[tuple[int, int], ...] = ()

    def __str__(self) -> str:
        where = ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in self.steps)
        label = "step" if len(self.steps) == 1 and self.steps[0][0] == self.steps[0][1] else "steps"
        return f"{self.topic}: {self.missing} of {self.published} missing" + (f" ({label} {where})" if where else "")


def published_steps(count: int, every: int, last_step: int) -> np.ndarray | None:
    """Plant steps of the messages the simulator published on a topic, ascending.

    Parameters
    ----------
    count : int
        Messages it published, 1.
    every : int
        Steps between two of them, 1 (>= 1): steps 0, every, 2 every, ... below ``last_step``, then ``last_step``.
    last_step : int
        The roll's last step K, 1 (>= 0).

    Returns
    -------
    np.ndarray or None
        (count,) int64 steps; None if that schedule does not give ``count`` messages.
    """
    if every < 1 or last_step < 0:
        return None
    steps = np.append(np.arange(0, last_step, every, dtype=np.int64), np.int64(last_step))
    return steps if len(steps) == count else None


def missing_runs(expected: np.ndarray, recorded: np.ndarray) -> tuple[tuple[int, int], ...]:
    """First and last step of every run of consecutive ``expected`` steps that ``recorded`` lacks.

    Consecutive means next to each other in ``expected`` (steps 10, 20, 30 of a message every 10
    steps form the run 10-30).
    """
    lacking = ~np.isin(expected, recorded)
    edges = np.diff(np.concatenate(([0], lacking.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return tuple((int(expected[a]), int(expected[b])) for a, b in zip(starts, ends, strict=True))


def topic_loss(topic: str, count: int, every: int, last_step: int, recorded: np.ndarray) -> TopicLoss | None:
    """What the bag lacks of one topic, or None if it holds every published message.

    Parameters
    ----------
    topic : str
        The topic.
    count, every : int
        What the simulator published on it (``SimStatus.published``, ``SimStatus.every``), 1.
    last_step : int
        The roll's last step K, 1.
    recorded : np.ndarray
        Plant step of every message of the topic in the bag (duplicates allowed).
    """
    expected = published_steps(count, every, last_step)
    if expected is None:
        distinct = len(np.unique(recorded))
        return TopicLoss(topic, count, count - distinct) if distinct < count else None
    runs = missing_runs(expected, recorded)
    if not runs:
        return None
    missing = int(np.count_nonzero(~np.isin(expected, recorded)))
    return TopicLoss(topic, count, missing, runs)


def recorded_steps(fields: Mapping[str, np.ndarray], rate_hz: float) -> np.ndarray | None:
    """Plant step of every message of a topic read from a bag (``read_bag`` fields), or None if they carry none.

    ebrake messages carry their ``step``; a ``/clock`` message only its time, whose step is
    ``round(t * rate_hz)`` (the simulator stamps step k with k / rate_hz s).
    """
    if "step" in fields:
        return fields["step"].astype(np.int64)
    if "clock" in fields:
        return np.rint(fields["clock"] * rate_hz).astype(np.int64)
    return None


def bag_losses(
    bag: str | Path, published: Mapping[str, tuple[int, int]], last_step: int, rate_hz: float
) -> dict[str, TopicLoss]:
    """What ``bag`` lacks of what the simulator published, by topic (empty: it holds the whole roll).

    A topic whose ``metadata.yaml`` count equals what was published counts as complete without
    being read (a duplicated message that hides a lost one on the same topic would pass: none has
    been seen); every other one is read (a killed recorder's bag is recovered first) and compared
    step by step.

    Parameters
    ----------
    bag : str or Path
        The bag folder.
    published : mapping of str to (int, int)
        Topic to (messages published, steps between two of them), from the final ``SimStatus``.
    last_step : int
        The roll's last step K (``SimStatus.step`` of the final status), 1.
    rate_hz : float
        The simulator's step rate, Hz (to tell the steps of ``/clock`` messages).
    """
    counts = acknowledged_counts(bag)
    suspect = [topic for topic, (count, _) in published.items() if counts.get(topic, 0) != count]
    if not suspect:
        return {}
    data = read_bag(bag, suspect)
    losses = {}
    for topic in suspect:
        count, every = published[topic]
        topic_data = data.topics.get(topic)
        if topic_data is None:
            loss = topic_loss(topic, count, every, last_step, np.zeros(0, dtype=np.int64))
        elif (recorded := recorded_steps(topic_data.fields, rate_hz)) is not None:
            loss = topic_loss(topic, count, every, last_step, recorded)
        else:  # messages without a step: only their number can be compared
            short = count - topic_data.count
            loss = TopicLoss(topic, count, short) if short > 0 else None
        if loss is not None:
            losses[topic] = loss
    return losses
