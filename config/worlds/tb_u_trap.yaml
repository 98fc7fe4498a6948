# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# A U-trap open toward the robot (back wall 2 m at x = 3.5 m, arms 1.2 m long); the goal behind it.
name: tb_u_trap
description: 'A U-trap between start and goal.'
profile: turtlebot
start: [0, 0]
target: [5.5, 0]
shapes:
- segment: {a: [2.3, 1], b: [3.5, 1]}
- segment: {a: [3.5, 1], b: [3.5, -1]}
- segment: {a: [3.5, -1], b: [2.3, -1]}
max_time_s: 200
