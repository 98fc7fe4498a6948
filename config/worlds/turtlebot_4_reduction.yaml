# TurtleBot 4 scale (docs/controller.md §7), after paper_4_reduction: two obstacles detected together, so the
# detection margin c is reduced until one is left, then the robot passes between them.
# b_o = r_obs 0.2 + robot 0.18 + margin 0.05 = 0.43 m; physical gap 0.9 m for a 0.36 m body;
# grown by l = 0.15 m the controller's disks leave a 0.14 m gap for p.
name: turtlebot_4_reduction
description: TurtleBot 4 scale, two obstacles (r_obs 0.2 m) detected at once, 0.9 m gap.
profile: turtlebot
start: [0.0, 0.0]
target: [4.0, 0.0]
obstacle_radius: 0.43
obstacles:
- [1.8, 0.65]
- [1.8, -0.65]
max_time_s: 90.0
