# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# turtlebot_2_two as shapes: circles r 0.2 and 0.3 m on alternate sides.
name: tb_phys_2_two
description: 'turtlebot_2_two as physical shapes (circles r 0.2 and 0.3 m).'
profile: turtlebot
start: [0, 0]
target: [5, 0]
shapes:
- circle: {centre: [1.6, 0.15], radius: 0.2}
- circle: {centre: [3.3, -0.2], radius: 0.3}
max_time_s: 90
