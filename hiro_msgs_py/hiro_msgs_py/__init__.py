"""hiro_msgs_py: the shared vocabulary of the HIRO Hand packages.

Pure modules (no rclpy): ``joints`` (names, order, units), ``topics``, ``qos``,
``joint_order``, ``image_codec``, ``errors``.  ``conversions`` converts ROS messages and so
imports the message packages; ``node_utils`` holds the small rclpy helpers every node shares.
"""
