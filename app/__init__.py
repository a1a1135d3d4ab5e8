"""digsite's application edge: the CLI, ROS 2 nodes, observers, recording and telemetry."""
