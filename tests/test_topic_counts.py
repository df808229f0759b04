"""The simulator's ``min_topic_subscribers``: readers to wait for per topic before step 0, or a line naming a fault."""

from __future__ import annotations

import pytest

from ebrake_sim.topic_counts import parse_topic_counts

TOPICS = ("/clock", "/ground_truth", "/sim_status")


def test_counts_are_read_per_topic():
    assert parse_topic_counts("", TOPICS) == {}
    assert parse_topic_counts("/sim_status=2,/ground_truth=1", TOPICS) == {"/sim_status": 2, "/ground_truth": 1}
    assert parse_topic_counts(" /clock = 0 , ", TOPICS) == {"/clock": 0}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("/sim_status", r"'/sim_status' must be topic=count"),
        ("/sim_status=-1", r"'/sim_status=-1' must be topic=count with an integer count >= 0"),
        ("/sim_status=1.5", r"integer count >= 0"),
        ("/brake_command=1", r"'/brake_command' is not a topic of the simulator"),
        ("/clock=1,/clock=2", r"/clock is given twice"),
    ],
)
def test_a_bad_entry_is_named(text, message):
    with pytest.raises(ValueError, match=r"parameter min_topic_subscribers: .*" + message):
        parse_topic_counts(text, TOPICS)
