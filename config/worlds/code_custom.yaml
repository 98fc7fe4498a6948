# Reference-code "custom" scenario.
name: code_custom
description: Reference-code "custom" scenario.
profile: paper
start: [0.3, 2.1]
target: [3.2, 2.1]
obstacle_radius: 0.3
obstacles:
- [1.0, 2.12]
- [1.6, 1.7]
max_time_s: 40.0
