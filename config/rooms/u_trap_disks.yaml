name: u_trap_disks
description: >-
  A U-trap of disks 2 cm apart (less than 2 c_min: no gap is passable), open toward the
  start, with the goal behind its bottom. The reactive controller alone cannot leave it
  (STUCK, recoveries, FAILED); with the planner node's global plan it goes round an arm.
  Run with `bringup config/rooms/u_trap_disks.yaml --planner`.
profile: robot
start: [0.0, 0.0]
target: [4.6, 0.0]
obstacle_radius: 0.25
obstacles: [[1.44, -1.04], [1.96, -1.04], [2.48, -1.04], [1.44, 1.04], [1.96, 1.04],
            [2.48, 1.04], [3.0, -1.04], [3.0, -0.52], [3.0, 0.0], [3.0, 0.52], [3.0, 1.04]]
max_time_s: 80
