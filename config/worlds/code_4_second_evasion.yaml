# Reference-code scenario 4 "Second obstacle evasion when p = 1". The code's centres are 0.566 apart, so b_o = 0.3 disks would overlap (paper eq. 4); this world uses b_o = 0.28.
name: code_4_second_evasion
description: Reference-code scenario 4 "Second obstacle evasion when p = 1". The code's
  centres are 0.566 apart, so b_o = 0.3 disks would overlap (paper eq. 4); this world
  uses b_o = 0.28.
profile: paper
start: [0.3, 2.1]
target: [3.2, 2.1]
obstacle_radius: 0.28
obstacles:
- [1.35, 2.15]
- [0.95, 1.75]
max_time_s: 40.0
