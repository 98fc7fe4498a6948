# Reference-code scenario 5 "4 obstacles, 4 starting conditions" (the first start).
name: code_5_four_obstacles
description: Reference-code scenario 5 "4 obstacles, 4 starting conditions" (the first
  start).
profile: paper
start: [0.3, 2.1]
target: [3.2, 2.1]
obstacle_radius: 0.3
obstacles:
- [1.0, 2.1]
- [1.6, 1.75]
- [1.6, 2.45]
- [2.2, 2.1]
max_time_s: 40.0
