# Paper scenario 4 (Fig. 9) = reference-code scenario 3 "Detection region reduction": simultaneous detection, repeated reductions of c, passage through the 0.1 gap.
name: paper_4_reduction
description: 'Paper scenario 4 (Fig. 9) = reference-code scenario 3 "Detection region
  reduction": simultaneous detection, repeated reductions of c, passage through the
  0.1 gap.'
profile: paper
start: [0.3, 2.1]
target: [3.2, 2.1]
obstacle_radius: 0.3
obstacles:
- [1.0, 2.45]
- [1.0, 1.75]
max_time_s: 40.0
