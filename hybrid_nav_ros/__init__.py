"""hybrid_nav_ros: hybrid feedback obstacle avoidance for ROS 2 (pure layers in control/, perception/, sim/)."""
