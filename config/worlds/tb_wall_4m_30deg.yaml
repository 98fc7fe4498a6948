# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# A 4 m wall (segment, thickness 0) across the path, rotated 30 deg from head-on,
# centred on the axis; the goal 2.5 m behind it.
name: tb_wall_4m_30deg
description: 'A 4 m wall across the path, rotated 30 deg from head-on.'
profile: turtlebot
start: [0, 0]
target: [5.5, 0]
shapes:
- segment: {a: [2, -1.7321], b: [4, 1.7321]}
max_time_s: 120
