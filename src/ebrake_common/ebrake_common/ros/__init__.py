"""The ROS helpers the nodes share (the only modules of the cores that import rclpy, besides the nodes)."""
