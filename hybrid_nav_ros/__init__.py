"""hybrid_nav_ros: hybrid feedback obstacle avoidance for ROS 2 (see README "Layout")."""
