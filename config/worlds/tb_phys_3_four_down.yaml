# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# turtlebot_3_four_down as shapes: four circles r 0.15 m stepping down.
name: tb_phys_3_four_down
description: 'turtlebot_3_four_down as physical shapes (four circles r 0.15 m).'
profile: turtlebot
start: [0, 0]
target: [6.5, 0]
shapes:
- circle: {centre: [1.3, 0], radius: 0.15}
- circle: {centre: [2.6, -0.2], radius: 0.15}
- circle: {centre: [3.9, -0.4], radius: 0.15}
- circle: {centre: [5.2, -0.5], radius: 0.15}
max_time_s: 120
