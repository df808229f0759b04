"""What the simulator node says: its messages of each plant step (refilled in place) and its end-of-roll line."""

from __future__ import annotations

import math
from collections.abc import Mapping

from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock

from ebrake_common.measurement import Measurement
from ebrake_msgs.msg import GroundSpeed, GroundTruth, SimStatus, WheelStates
from ebrake_sim.plant import Plant
from ebrake_sim.plant_truth import Truth


def stamp(msg_stamp: Time, nanoseconds: int) -> None:
    """Write ``nanoseconds`` (sim time, ns) into a ``builtin_interfaces/Time``."""
    msg_stamp.sec, msg_stamp.nanosec = divmod(nanoseconds, 1_000_000_000)


class StepMessages:
    """/clock, /ground_speed, /wheel_states, /ground_truth and /sim_status of a step, refilled in place.

    No message is allocated on the per-step path, and the fixed-size arrays are written element by
    element (assigning a list would build a new numpy array). The truth's surface names, optimal slips
    and peak frictions change only with the runway segment, so they are written when it changes.
    """

    def __init__(self) -> None:
        self._clock = Clock()
        self._speed = GroundSpeed()
        self._wheels = WheelStates()
        self._truth = GroundTruth()
        self._status = SimStatus()
        self._shown_segment = -1

    def clock(self, ns: int) -> Clock:
        """/clock at sim time ``ns``, ns."""
        msg = self._clock
        stamp(msg.clock, ns)
        return msg

    def speed(self, step: int, ns: int, m: Measurement) -> GroundSpeed:
        """The measured ground speed of ``step``, stamped ``ns``."""
        msg = self._speed
        stamp(msg.header.stamp, ns)
        msg.step = step
        msg.speed = m.speed
        return msg

    def wheels(self, step: int, ns: int, m: Measurement) -> WheelStates:
        """The measured wheel rates and torques of ``step``, stamped ``ns``."""
        msg = self._wheels
        stamp(msg.header.stamp, ns)
        msg.step = step
        msg.angular_rate[0], msg.angular_rate[1] = m.wheel_rates
        msg.brake_torque[0], msg.brake_torque[1] = m.torques
        return msg

    def truth(self, step: int, ns: int, t: Truth, segment: int) -> GroundTruth:
        """The true state of ``step`` on runway segment ``segment``, stamped ``ns``."""
        msg = self._truth
        stamp(msg.header.stamp, ns)
        msg.step = step
        msg.position = t.position
        msg.speed = t.speed
        msg.angular_rate[0], msg.angular_rate[1] = t.wheel_rates
        if segment != self._shown_segment:
            self._shown_segment = segment
            msg.surface = list(t.surfaces)
            msg.optimal_slip[0], msg.optimal_slip[1] = t.optimal_slip
            msg.peak_friction[0], msg.peak_friction[1] = t.peak_friction
        msg.slip[0], msg.slip[1] = t.slip
        msg.friction[0], msg.friction[1] = t.friction
        msg.normal_load[0], msg.normal_load[1] = t.normal_load
        msg.brake_torque[0], msg.brake_torque[1] = t.torques
        return msg

    def status(self, ns: int, state: int, plant: Plant, missed: int, rejected: int, deadline_misses: int) -> SimStatus:
        """The roll's status at the plant's step, stamped ``ns``: ``state`` (SimStatus.STATE_*) and the counts."""
        msg = self._status
        stamp(msg.header.stamp, ns)
        msg.step = plant.step_index
        msg.state = state
        msg.position = plant.position
        msg.elapsed = plant.time
        msg.stopping_distance = float(plant.stopping_distance)
        msg.stopping_time = float(plant.stopping_time)
        msg.missed_steps = missed
        msg.rejected_commands = rejected
        msg.deadline_misses = deadline_misses
        msg.reason = plant.reason
        return msg


def roll_summary(
    plant: Plant, wall: float, busy: float, counts: Mapping[str, int], slip: float, published: Mapping[str, int]
) -> str:
    """The node's line at the end of the roll.

    Parameters
    ----------
    plant : Plant
        The plant after its last step.
    wall, busy : float
        Wall time of the roll and the part of it not spent waiting for commands, s.
    counts : mapping of str to int
        Command counts (missed, rejected, stale, foreign, early) and deadline misses, by name.
    slip : float
        Wall-clock schedule slip, s.
    published : mapping of str to int
        Messages published per topic (as remapped).
    """
    steps = plant.step_index
    rate = steps / wall if wall > 0 else math.inf
    return (
        f"roll ended ({plant.reason}) at step {steps}, t = {plant.time:.3f} s, x = {plant.position:.2f} m;"
        f" stopping distance {plant.stopping_distance:.2f} m, time {plant.stopping_time:.3f} s;"
        f" {rate:.0f} steps/s wall, {busy / max(steps, 1) * 1e6:.0f} us/step busy in the sim; "
        + ", ".join(f"{name.replace('_', ' ')} {n}" for name, n in counts.items())
        + f", schedule slip {slip:.6f} s; published "
        + ", ".join(f"{topic} {n}" for topic, n in published.items())
    )
