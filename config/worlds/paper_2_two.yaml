# Paper scenario 2 (Fig. 7): o1 passed below (W1), o2 above (W2).
name: paper_2_two
description: 'Paper scenario 2 (Fig. 7): o1 passed below (W1), o2 above (W2).'
profile: paper
start: [0.3, 2.1]
target: [3.2, 2.1]
obstacle_radius: 0.3
obstacles:
- [1.0, 2.2]
- [2.0, 1.95]
max_time_s: 40.0
