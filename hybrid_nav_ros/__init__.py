"""hybrid_nav_ros: hybrid feedback obstacle avoidance for ROS 2 (pure core in ``core``)."""
