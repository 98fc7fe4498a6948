# Robot-scale version of paper_3_four_down (coordinates 2*(p - (0.3, 2.1)) m, b_o = 0.5 m, robot profile).
name: robot_3_four_down
description: Robot-scale version of paper_3_four_down (coordinates 2*(p - (0.3, 2.1))
  m, b_o = 0.5 m, robot profile).
profile: robot
start: [0.0, 0.0]
target: [5.8, 0.0]
obstacle_radius: 0.5
obstacles:
- [0.8, 0.0]
- [2.0, -0.2]
- [3.2, -0.4]
- [4.4, -0.5]
max_time_s: 90.0
