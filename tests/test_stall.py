"""The stall line a node logs names the stalled node, and the orchestrator reads the same name back."""

from __future__ import annotations

from ebrake_common.stall import stall_message, stalled_node


def test_stall_line_names_the_publisher_of_the_missing_topic_and_reads_back():
    line = stall_message(120, ["/friction_estimate"], ["estimator"], 10.0)
    assert "step 120" in line and "/friction_estimate" in line and "10 s" in line
    log = f"[INFO] starting\n[ERROR] [1.0] [controller]: {line}\n"
    assert stalled_node(log) == "estimator"


def test_the_last_stall_line_wins_and_no_publisher_names_nobody():
    first = stall_message(5, ["/brake_command"], ["controller"], 20.0)
    assert stalled_node(first + "\n" + stall_message(7, ["/wheel_states"], [], 10.0)) is None
    assert "no publisher on /wheel_states" in stall_message(7, ["/wheel_states"], [], 10.0)
    assert stalled_node("roll ended (stopped) at step 7515") is None
