"""How often stopping a subscriber process (SIGSTOP) freezes its publisher, and for how long.

Fast DDS's shared-memory transport (which rmw_fastrtps always adds on ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``)
passes each sample through a queue guarded by an inter-process mutex in the reader's port. A reader process
stopped while it holds that mutex (while it takes a sample off its queue) blocks every writer that pushes to
the port until a timed lock gives up. This is what a frozen node (debugger, SIGSTOP, a swapped-out process)
does to its publishers; a slow Python callback does not, the transport's listener thread stays free.

A publisher sends a ``std_msgs/Float64`` every millisecond (reliable, depth 1000, the graph's QoS) to a
subscriber in a child process; the subscriber is stopped at a random moment, for ``--stop`` wall seconds,
``--stops`` times. Every publish made while it is stopped is timed; a publish longer than 0.1 s counts as a
freeze, and the freeze lasts until a publish returns in under 0.1 s again. Prints one JSON document.

Example::

    python scripts/check_stop_coupling.py --stops 600
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from ebrake_bringup.domain import acquire_domain_id, apply_to_current_process

FROZEN_S = 0.1
"""A publish longer than this, s, is a freeze: an unblocked one takes well under a millisecond."""


def _subscriber() -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    rclpy.init()
    node = rclpy.create_node("stop_coupling_subscriber")
    node.create_subscription(
        Float64, "stop_coupling", lambda _: None, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    )
    rclpy.spin(node)


def _publish_while_stopped(pub, msg, child: subprocess.Popen, stop_s: float) -> float:
    """Stop the child, publish every millisecond until ``stop_s`` has passed and no publish blocks; freeze, s."""
    os.kill(child.pid, signal.SIGSTOP)
    start = time.monotonic()
    frozen = 0.0
    try:
        while True:
            t0 = time.monotonic()
            pub.publish(msg)
            took = time.monotonic() - t0
            if took > FROZEN_S:
                frozen += took
            elif time.monotonic() - start >= stop_s:
                return frozen
            time.sleep(0.001)
    finally:
        os.kill(child.pid, signal.SIGCONT)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stops", type=int, default=600, help="how many times the subscriber is stopped, >= 1")
    parser.add_argument("--stop", type=float, default=0.2, help="wall seconds of each stop, > 0")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random stop moments")
    parser.add_argument("--subscriber", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.subscriber:
        _subscriber()
        return 0
    if args.stops < 1:
        parser.error(f"--stops must be >= 1, got {args.stops}")
    if not args.stop > 0:
        parser.error(f"--stop must be > 0 s, got {args.stop}")

    lease = acquire_domain_id()
    apply_to_current_process(lease)
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    rclpy.init()
    node = rclpy.create_node("stop_coupling_publisher")
    pub = node.create_publisher(
        Float64, "stop_coupling", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    )
    child = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--subscriber"])
    rng = random.Random(args.seed)
    freezes: list[float] = []
    try:
        while pub.get_subscription_count() == 0:
            time.sleep(0.05)
        msg = Float64()
        for _ in range(args.stops):
            # Publish at 1 kHz up to a random moment, so that the stop lands anywhere in the reader's cycle.
            until = time.monotonic() + rng.uniform(0.005, 0.02)
            while time.monotonic() < until:
                pub.publish(msg)
                time.sleep(0.001)
            frozen = _publish_while_stopped(pub, msg, child, args.stop)
            if frozen > 0:
                freezes.append(frozen)
    finally:
        child.kill()
        child.wait()
        node.destroy_node()
        rclpy.shutdown()
        lease.release()
    print(
        json.dumps(
            {
                "stops": args.stops,
                "stop_s": args.stop,
                "freezes": len(freezes),
                "freeze_share": len(freezes) / args.stops,
                "freeze_s": sorted(round(f, 3) for f in freezes),
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
