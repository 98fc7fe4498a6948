# Robot-scale version of code_4_second_evasion (coordinates 2*(p - (0.3, 2.1)) m, b_o = 0.5 m, robot profile).
name: robot_code_4_second_evasion
description: Robot-scale version of code_4_second_evasion (coordinates 2*(p - (0.3,
  2.1)) m, b_o = 0.5 m, robot profile).
profile: robot
start: [0.0, 0.0]
target: [5.8, 0.0]
obstacle_radius: 0.5
obstacles:
- [2.1, 0.1]
- [1.3, -0.7]
max_time_s: 90.0
