# Robot-scale version of code_custom (coordinates 2*(p - (0.3, 2.1)) m, b_o = 0.5 m, robot profile).
name: robot_code_custom
description: Robot-scale version of code_custom (coordinates 2*(p - (0.3, 2.1)) m,
  b_o = 0.5 m, robot profile).
profile: robot
start: [0.0, 0.0]
target: [5.8, 0.0]
obstacle_radius: 0.5
obstacles:
- [1.4, 0.04]
- [2.6, -0.8]
max_time_s: 90.0
