"""Readers per topic that the simulator waits for before step 0, as its ``min_topic_subscribers`` parameter gives them.

Discovery matches each writer-reader pair on its own, and a discovery sample that is lost is repaired
only at the next heartbeat, seconds later: a reader that exists long before step 0 (the recorder's)
can still be matched with the simulator's writer of one topic after its first hundreds of steps, and
misses them. Only whoever starts the graph knows who reads what; it writes the counts as
``"/ground_truth=1,/sim_status=2"``, and the simulator starts once each topic has that many matched readers.
"""

from __future__ import annotations

from collections.abc import Sequence

PARAMETER = "min_topic_subscribers"


def parse_topic_counts(text: str, topics: Sequence[str]) -> dict[str, int]:
    """The counts in ``text``: ``"/a=1,/b=2"`` gives ``{"/a": 1, "/b": 2}``, an empty text ``{}``.

    Parameters
    ----------
    text : str
        Comma-separated ``topic=count`` entries (spaces allowed around them).
    topics : sequence of str
        The topics an entry may name (the simulator's).

    Raises
    ------
    ValueError
        An entry that is not ``topic=count``, names another topic or a topic twice, or has a count
        that is not an integer >= 0; the message names the parameter and the entry.
    """
    counts: dict[str, int] = {}
    for entry in filter(None, (part.strip() for part in text.split(","))):
        topic, sep, count = (s.strip() for s in entry.partition("="))
        if not sep or not (count.isascii() and count.isdigit()):
            raise ValueError(f"parameter {PARAMETER}: {entry!r} must be topic=count with an integer count >= 0")
        if topic not in topics:
            raise ValueError(f"parameter {PARAMETER}: {topic!r} is not a topic of the simulator ({', '.join(topics)})")
        if topic in counts:
            raise ValueError(f"parameter {PARAMETER}: {topic} is given twice")
        counts[topic] = int(count)
    return counts
