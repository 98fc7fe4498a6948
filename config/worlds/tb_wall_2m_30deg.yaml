# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# A 2 m wall (segment, thickness 0) across the path, rotated 30 deg from head-on,
# centred on the axis; the goal 2.5 m behind it.
name: tb_wall_2m_30deg
description: 'A 2 m wall across the path, rotated 30 deg from head-on.'
profile: turtlebot
start: [0, 0]
target: [5.5, 0]
shapes:
- segment: {a: [2.5, -0.866], b: [3.5, 0.866]}
max_time_s: 120
