"""Thin rclpy nodes wiring parameters, timers and topics to the ROS-free core."""
