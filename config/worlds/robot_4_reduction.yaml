# Robot-scale version of paper_4_reduction (coordinates 2*(p - (0.3, 2.1)) m, b_o = 0.5 m, robot profile).
name: robot_4_reduction
description: Robot-scale version of paper_4_reduction (coordinates 2*(p - (0.3, 2.1))
  m, b_o = 0.5 m, robot profile).
profile: robot
start: [0.0, 0.0]
target: [5.8, 0.0]
obstacle_radius: 0.5
obstacles:
- [1.4, 0.7]
- [1.4, -0.7]
max_time_s: 90.0
