# TurtleBot 4 scale (docs/controller.md §7): one obstacle on the start-target axis.
# b_o = r_obs 0.2 + robot radius 0.18 + margin 0.05 = 0.43 m; the look-ahead controller inflates
# it by l = 0.15 m. Detection reaches b_o + l + c0 = 1.03 m from the centre (lidar 1.5-3.5 m).
name: turtlebot_1_single
description: TurtleBot 4 scale, one obstacle (r_obs 0.2 m) on the start-target axis.
profile: turtlebot
start: [0.0, 0.0]
target: [4.0, 0.0]
obstacle_radius: 0.43
obstacles:
- [1.8, 0.0]
max_time_s: 90.0
