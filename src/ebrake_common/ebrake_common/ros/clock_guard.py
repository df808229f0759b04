"""Keep a forged /clock from killing a ``use_sim_time`` node: rclpy's own /clock handler, guarded.

rclpy's time source turns every /clock message into the node's ROS time; a negative time makes
it raise ("Seconds value must not be negative") inside the executor, which ends the node. The
nodes stamp and decide by plant step, never by ROS time, so a /clock that no plant can have
published (negative, a nanosecond field of a second or more, beyond the simulator's longest
roll) is refused before rclpy sees it: logged (throttled) and counted by the node's
:class:`~ebrake_common.ros.input_guard.InputGuard` under ``/clock clock (ros time)``. A plausible forged
time is taken as ROS time, which no decision of these nodes reads.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from ebrake_common.log_throttle import LogThrottle
from ebrake_common.roll_limits import MAX_TIME_S
from ebrake_common.ros.input_guard import InputGuard

CLOCK_MARGIN_S = 1.0
"""Slack above ``MAX_TIME_S`` for the final step after a roll ends at its time limit, s."""


def clock_problem(msg: Clock) -> str | None:
    """Why a /clock message cannot come from the simulator, or None."""
    sec, nanosec = msg.clock.sec, msg.clock.nanosec
    if sec < 0:
        return "negative time"
    if nanosec >= 1_000_000_000:
        return "nanosec is 1 s or more"
    if sec + 1e-9 * nanosec > MAX_TIME_S + CLOCK_MARGIN_S:
        return f"beyond the longest roll ({MAX_TIME_S:g} s): in the future"
    return None


def guard_time_source(node: Node, guard: InputGuard, on_reject: Callable[[], None] | None = None) -> None:
    """Put :func:`clock_problem` in front of rclpy's /clock handler of ``node`` (if it uses sim time).

    ``on_reject`` runs after a refused message, at most once a second (the node publishes its /diagnostics).
    """
    # rclpy keeps the time source and its subscription private; there is no public hook before its handler.
    subscription = getattr(getattr(node, "_time_source", None), "_clock_sub", None)
    if subscription is None:
        return
    handler = subscription.callback
    throttle = LogThrottle()

    def checked(msg: Clock) -> None:
        why = clock_problem(msg)
        if why is None:
            handler(msg)
            return
        guard.reject("/clock", "clock (ros time)", msg.clock.sec + 1e-9 * msg.clock.nanosec, why)
        if on_reject is not None and throttle.allow():
            on_reject()

    subscription.callback = checked
