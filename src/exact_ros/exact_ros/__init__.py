"""ExACT ROS 2 nodes: thin rclpy wrappers that wire parameters, topics and timers to the ``exact`` core."""
