# Physical shapes at TurtleBot 4 scale (turtlebot profile: robot_radius 0.18 m, safety_margin
# 0.05 m, so rho = 0.23 m: a circle of radius r is the disk b_o = r + 0.23 m).
# A person (circle r 0.25 m) walks across the path at x = 3 m at 0.3 m/s, back and forth
# between y = -2.1 and 2.1 m; first crossing of the axis at t = 7.0 s, when the robot
# (v_max 0.28 m/s) is about 1 m before it.
name: tb_person_crossing_03
description: 'A person (r 0.25 m) crossing the path at 0.3 m/s.'
profile: turtlebot
start: [0, 0]
target: [6, 0]
shapes:
- moving_circle: {radius: 0.25, waypoints: [[3, -2.1], [3, 2.1]], speed: 0.3, loop: false}
max_time_s: 120
