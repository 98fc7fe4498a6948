# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# turtlebot_1_single as shapes: one circle r 0.2 m on the axis.
name: tb_phys_1_single
description: 'turtlebot_1_single as physical shapes (circle r 0.2 m).'
profile: turtlebot
start: [0, 0]
target: [4, 0]
shapes:
- circle: {centre: [1.8, 0], radius: 0.2}
max_time_s: 90
