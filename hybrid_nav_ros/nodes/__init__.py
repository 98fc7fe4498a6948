"""ROS 2 adapters: one node per module; they translate messages and parameters only."""
