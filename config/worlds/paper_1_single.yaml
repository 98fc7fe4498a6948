# Paper scenario 1 (Fig. 5): one obstacle on the start-target axis; passed below (W1).
name: paper_1_single
description: 'Paper scenario 1 (Fig. 5): one obstacle on the start-target axis; passed
  below (W1).'
profile: paper
start: [0.3, 2.1]
target: [3.2, 2.1]
obstacle_radius: 0.3
obstacles:
- [1.0, 2.1]
max_time_s: 40.0
