# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# turtlebot_4_reduction as shapes: two circles r 0.2 m with a 0.9 m physical gap.
name: tb_phys_4_reduction
description: 'turtlebot_4_reduction as physical shapes (two circles r 0.2 m, 0.9 m gap).'
profile: turtlebot
start: [0, 0]
target: [4, 0]
shapes:
- circle: {centre: [1.8, 0.65], radius: 0.2}
- circle: {centre: [1.8, -0.65], radius: 0.2}
max_time_s: 90
