# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# Two boxes 0.8 x 0.8 m on either side of the axis with a 0.9 m gap between them.
name: tb_two_boxes_gap
description: 'Two boxes with a 0.9 m gap on the axis.'
profile: turtlebot
start: [0, 0]
target: [6.5, 0]
shapes:
- polygon: [[3, 0.45], [3.8, 0.45], [3.8, 1.25], [3, 1.25]]
- polygon: [[3, -1.25], [3.8, -1.25], [3.8, -0.45], [3, -0.45]]
max_time_s: 120
