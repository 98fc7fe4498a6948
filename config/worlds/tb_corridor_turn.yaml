# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# A 1.5 m corridor that turns left by 90 deg (inner corner at (3.25, 0.75) m); the goal
# round the corner.
name: tb_corridor_turn
description: 'A 1.5 m corridor with a 90 deg turn.'
profile: turtlebot
start: [0, 0]
target: [4, 4]
shapes:
- segment: {a: [-1, -0.75], b: [4.75, -0.75]}
- segment: {a: [4.75, -0.75], b: [4.75, 5.5]}
- segment: {a: [-1, 0.75], b: [3.25, 0.75]}
- segment: {a: [3.25, 0.75], b: [3.25, 5.5]}
max_time_s: 200
