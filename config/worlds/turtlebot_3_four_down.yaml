# TurtleBot 4 scale (docs/controller.md §7), after paper_3_four_down: four small obstacles stepping down,
# each pushing the robot the same way. b_o = r_obs 0.15 + robot 0.18 + margin 0.05 = 0.38 m;
# grown by l = 0.15 m the controller's disks leave 0.24-0.28 m gaps between neighbours.
name: turtlebot_3_four_down
description: TurtleBot 4 scale, four obstacles (r_obs 0.15 m) stepping down.
profile: turtlebot
start: [0.0, 0.0]
target: [6.5, 0.0]
obstacle_radius: 0.38
obstacles:
- [1.3, 0.0]
- [2.6, -0.2]
- [3.9, -0.4]
- [5.2, -0.5]
max_time_s: 120.0
