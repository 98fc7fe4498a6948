# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# Two 4 x 4 m rooms joined by a 0.9 m door (centre y = 1.1 m, off the straight line)
# in the dividing wall at x = 3 m; walls are segments meeting at the corners.
name: tb_rooms_door_09_off
description: 'Two rooms joined by a 0.9 m door off the straight line.'
profile: turtlebot
start: [0, 0]
target: [5.5, 0]
shapes:
- segment: {a: [-1, -2], b: [7, -2]}
- segment: {a: [7, -2], b: [7, 2]}
- segment: {a: [7, 2], b: [-1, 2]}
- segment: {a: [-1, 2], b: [-1, -2]}
- segment: {a: [3, -2], b: [3, 0.65]}
- segment: {a: [3, 1.55], b: [3, 2]}
max_time_s: 200
