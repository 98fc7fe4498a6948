# Paper scenario 3 (Fig. 8) = reference-code scenario 6 "4 obstacles, all pushing down": passed with q = 1 throughout.
name: paper_3_four_down
description: 'Paper scenario 3 (Fig. 8) = reference-code scenario 6 "4 obstacles,
  all pushing down": passed with q = 1 throughout.'
profile: paper
start: [0.3, 2.1]
target: [3.2, 2.1]
obstacle_radius: 0.3
obstacles:
- [0.7, 2.1]
- [1.3, 2.0]
- [1.9, 1.9]
- [2.5, 1.85]
max_time_s: 40.0
