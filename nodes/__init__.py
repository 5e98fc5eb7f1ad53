"""railvib ROS 2 nodes: thin rclpy wrappers over the railvib core (one module per node)."""
