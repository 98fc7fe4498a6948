# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# An L-shaped wall in front of the goal: 2.2 m across the path at x = 3.5 m and 1.2 m along
# it toward the goal from the upper end.
name: tb_l_shape
description: 'An L-shaped wall in front of the goal.'
profile: turtlebot
start: [0, 0]
target: [5, 0]
shapes:
- segment: {a: [3.5, -1.2], b: [3.5, 1]}
- segment: {a: [3.5, 1], b: [4.7, 1]}
max_time_s: 200
