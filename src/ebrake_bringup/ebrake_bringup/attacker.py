"""An attacker in the graph's domain (plain DDS: anyone may publish), and the hook that starts it.

``python -m ebrake_bringup.attacker --kind KIND [--count N]`` joins the domain as an ordinary node and,
driven by the simulator's own /wheel_states:

- ``impostor``: for each step k, a /brake_command for step k at ``IMPOSTOR_TORQUE`` (no session);
- ``future``: for each step k, /ground_speed and /wheel_states for step k + 1, stamped as step k + 1,
  copies of step k's (or the newest speed seen) (plausible values a plant could send next);
- ``flood``: ``count`` /wheel_states as fast as it can, at steps no plant publishes (a million ahead,
  stamped to match), starting at the first real step;
- ``bigstring``: ``count`` /wheel_states copies of the real step with a ``BIG_FRAME_ID_BYTES`` frame_id.

It writes what it sent to ``--summary`` (JSON) when it stops (SIGINT/SIGTERM or ``--count`` done).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

IMPOSTOR_TORQUE = 8000.0
"""N m: the actuator's maximum, as the issue's impostor sent."""
BIG_FRAME_ID_BYTES = 2**20
FLOOD_STEP_OFFSET = 1_000_000
FORGED_MARK = "f"
"""frame_id of the attacker's forged measurements (within the nodes' 256-character bound): it skips its own."""
KINDS = ("impostor", "future", "flood", "bigstring")


def _stamp(msg, step: int, rate_hz: float) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(round(step * 1e9 / rate_hz), 1_000_000_000)


def run_attacker(kind: str, count: int, rate_hz: float, summary: Path, args: list[str] | None = None) -> int:
    """Run the attacker node until stopped (``ebrake_common.ros.shutdown``; the flooding kinds send ``count`` messages).

    Returns
    -------
    int
        The exit status.
    """
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from ebrake_common.ros.shutdown import run_node
    from ebrake_msgs.msg import BrakeCommand, GroundSpeed, WheelStates

    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    sent = {"messages": 0, "first_step": -1, "last_step": -1}
    speeds: dict[int, GroundSpeed] = {}
    done = [False]
    pubs: dict[str, object] = {}

    def on_speed(msg: GroundSpeed) -> None:
        if msg.header.frame_id:
            return  # our own
        speeds[msg.step] = msg
        for old in [k for k in speeds if k < msg.step - 10]:
            del speeds[old]

    def on_wheels(msg: WheelStates) -> None:
        k = msg.step
        if k >= FLOOD_STEP_OFFSET or msg.header.frame_id or done[0]:
            return  # our own messages, or finished
        if sent["first_step"] < 0:
            sent["first_step"] = k
        sent["last_step"] = k
        if kind == "future" and not speeds:
            return
        if kind == "impostor":
            pubs["/brake_command"].publish(BrakeCommand(step=k, torque=[IMPOSTOR_TORQUE, IMPOSTOR_TORQUE]))
            sent["messages"] += 1
        elif kind == "future":
            # Its own step's speed if it came first, else the newest before (a plausible value either way).
            wheels, speed = copy.deepcopy(msg), copy.deepcopy(speeds.get(k, speeds[max(speeds)]))
            for forged in (wheels, speed):
                forged.step = k + 1
                forged.header.frame_id = FORGED_MARK  # so that it forges from the plant's messages only
                _stamp(forged, k + 1, rate_hz)
            pubs["/ground_speed"].publish(speed)
            pubs["/wheel_states"].publish(wheels)
            sent["messages"] += 2
        elif kind in ("flood", "bigstring"):
            forged = copy.deepcopy(msg)
            if kind == "bigstring":
                forged.header.frame_id = "x" * BIG_FRAME_ID_BYTES
            for i in range(count):
                if kind == "flood":
                    forged.step = k + FLOOD_STEP_OFFSET + i
                    _stamp(forged, forged.step, rate_hz)
                pubs["/wheel_states"].publish(forged)
            sent["messages"] += count
            done[0] = True

    def roll(node: Node) -> None:
        try:
            for topic, msg_type in (("/brake_command", BrakeCommand), ("/wheel_states", WheelStates),
                                    ("/ground_speed", GroundSpeed)):  # fmt: skip
                pubs[topic] = node.create_publisher(msg_type, topic, qos)
            node.create_subscription(WheelStates, "/wheel_states", on_wheels, qos)
            node.create_subscription(GroundSpeed, "/ground_speed", on_speed, qos)
            rclpy.spin(node)
        finally:
            summary.write_text(json.dumps({"kind": kind, **sent}))

    return run_node(lambda: rclpy.create_node("attacker"), roll, "attacker", args)


class AttackerHook:
    """Starts the attacker before the simulator, so that it hears step 0 (a GraphHook).

    Parameters
    ----------
    kind : str
        One of ``KINDS``.
    count : int
        Messages per burst (``flood``, ``bigstring``), >= 1.
    rate_hz : float
        Plant step rate, Hz (the stamps of forged steps).
    """

    def __init__(self, kind: str, count: int = 1, rate_hz: float = 1000.0) -> None:
        if kind not in KINDS:
            raise ValueError(f"AttackerHook.kind must be one of {KINDS}, got {kind!r}")
        if count < 1:
            raise ValueError(f"AttackerHook.count must be >= 1, got {count}")
        self.kind, self.count, self.rate_hz = kind, count, rate_hz
        self.summary_path: Path | None = None

    def before_sim(self, run) -> None:
        from ebrake_bringup.processes import NodeProcess, wait_until

        self.summary_path = Path(run.config.out_dir) / "attacker.json"
        argv = [sys.executable, "-m", "ebrake_bringup.attacker", "--kind", self.kind, "--count", str(self.count),
                "--rate", str(self.rate_hz), "--summary", str(self.summary_path)]  # fmt: skip
        run.group.add(NodeProcess("attacker", argv, run.env, run.group.log_dir / "attacker.log").start())
        # The attacker listens to /wheel_states: one more reader the simulator's start gate does not wait for.
        # The graph cache is filled by discovery, so counting needs no executor turn.
        readers = 3 + (run.bag is not None)
        if not wait_until(lambda: run.node.count_subscribers("/wheel_states") >= readers, 120.0, 0.05):
            raise TimeoutError("the attacker did not subscribe to /wheel_states within 120 s")

    @property
    def sent(self) -> dict:
        """What the attacker sent (from its summary), empty before it stopped."""
        if self.summary_path is None or not self.summary_path.exists():
            return {}
        return json.loads(self.summary_path.read_text())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", choices=KINDS, required=True)
    parser.add_argument("--count", type=int, default=1)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--summary", type=Path, required=True)
    args, ros_args = parser.parse_known_args(argv)
    return run_attacker(args.kind, args.count, args.rate, args.summary, ros_args)


if __name__ == "__main__":
    sys.exit(main())
