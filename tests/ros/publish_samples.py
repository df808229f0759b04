"""Separate process: publishes the sample of every message type until stopped."""

import rclpy
from msg_samples import MESSAGE_TYPES, sample, topic_of
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("sample_publisher")
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publishers = [(node.create_publisher(t, topic_of(t), qos), sample(t)) for t in MESSAGE_TYPES]

    def publish() -> None:
        for pub, msg in publishers:
            pub.publish(msg)

    node.create_timer(0.1, publish)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
