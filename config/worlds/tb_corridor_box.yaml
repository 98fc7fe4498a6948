# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# A 1.5 m corridor (walls at y = +-0.75 m) with a box 0.6 x 0.6 m near the upper wall:
# the gap beside it is 0.85 m (0.39 m once both sides are inflated by rho).
name: tb_corridor_box
description: 'A 1.5 m corridor with a box leaving a 0.85 m gap.'
profile: turtlebot
start: [0, 0]
target: [7, 0]
shapes:
- segment: {a: [-1, 0.75], b: [8, 0.75]}
- segment: {a: [-1, -0.75], b: [8, -0.75]}
- polygon: [[3, 0.1], [3.6, 0.1], [3.6, 0.7], [3, 0.7]]
max_time_s: 150
