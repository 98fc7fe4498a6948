# Robot-scale version of code_5_four_obstacles (coordinates 2*(p - (0.3, 2.1)) m, b_o = 0.5 m, robot profile).
name: robot_code_5_four_obstacles
description: Robot-scale version of code_5_four_obstacles (coordinates 2*(p - (0.3,
  2.1)) m, b_o = 0.5 m, robot profile).
profile: robot
start: [0.0, 0.0]
target: [5.8, 0.0]
obstacle_radius: 0.5
obstacles:
- [1.4, 0.0]
- [2.6, -0.7]
- [2.6, 0.7]
- [3.8, 0.0]
max_time_s: 90.0
