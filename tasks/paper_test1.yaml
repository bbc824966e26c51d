# The paper's test 1 (Section 4.2.1): sweep the rectangle x in [-0.2675, 1.3325],
# y in [0.2, 1.4] in 40 rows of 40 points, top to bottom, zig-zag, starting at
# the upper-left corner; from Fig. 4's posture d1 = 1.065, d4 = 0.
robot: planar_4p
description: Paper test 1, sweeping a rectangle
path: {kind: raster, x: [-0.2675, 1.3325], y: [1.4, 0.2], rows: 40, points_per_row: 40}
initial: {d1: 1.065, d4: 0.0}
solver:
  method: adaptive
  tolerance: 1.0e-10
  max_iterations: 100
  # The robot reports the CI of S and has no joint limits: see "Steering the paper's robot"
  # in the docs (concepts/steering.md).
  adaptive: {steer_measure: eliminated, steer_speed: 10}
reference:
  source: paper
  methods:
    fixed: {gci: 0.35276, time_per_point_s: 4.0e-4}
    adaptive-grid: {gci: 0.98313, ci_min: 0.75032, ci_max: 1.0, time_per_point_s: 11.25e-3}
