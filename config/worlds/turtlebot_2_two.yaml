# TurtleBot 4 scale (docs/controller.md §7): two obstacles of different size on alternate sides of the axis.
# b_o = r_obs + robot radius 0.18 + margin 0.05: 0.43 m (r_obs 0.2) and 0.53 m (r_obs 0.3).
name: turtlebot_2_two
description: TurtleBot 4 scale, two obstacles (r_obs 0.2 and 0.3 m) on alternate sides.
profile: turtlebot
start: [0.0, 0.0]
target: [5.0, 0.0]
obstacle_radius: 0.43
obstacles:
- [1.6, 0.15]
- {centre: [3.3, -0.2], radius: 0.53}
max_time_s: 90.0
