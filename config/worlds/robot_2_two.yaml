# Robot-scale version of paper_2_two (coordinates 2*(p - (0.3, 2.1)) m, b_o = 0.5 m, robot profile).
name: robot_2_two
description: Robot-scale version of paper_2_two (coordinates 2*(p - (0.3, 2.1)) m,
  b_o = 0.5 m, robot profile).
profile: robot
start: [0.0, 0.0]
target: [5.8, 0.0]
obstacle_radius: 0.5
obstacles:
- [1.4, 0.2]
- [3.4, -0.3]
max_time_s: 90.0
