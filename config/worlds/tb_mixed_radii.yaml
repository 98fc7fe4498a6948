# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# Mixed radii: two table legs (r 0.1 m, 0.6 m apart), a bin (r 0.3 m) and a pillar
# (r 0.8 m) along the way; one fit radius cannot describe them all.
name: tb_mixed_radii
description: 'Mixed radii: legs r 0.1 m, a bin r 0.3 m, a pillar r 0.8 m.'
profile: turtlebot
start: [0, 0]
target: [8, 0]
shapes:
- circle: {centre: [1.6, 0.45], radius: 0.1}
- circle: {centre: [1.6, -0.35], radius: 0.1}
- circle: {centre: [3.2, -0.35], radius: 0.3}
- circle: {centre: [5.3, 0.3], radius: 0.8}
max_time_s: 150
