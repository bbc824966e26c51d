# The paper's test 1 (Section 4.2.1), as tasks/paper_test1.yaml, but with the start
# posture searched: d1 and d4 are chosen in the bounds below (d3, d6 solved at the
# first target) for the best GCI of the whole task. The feet range over [-8, 8]: in
# the smaller box [0.5, 2] x [-1, 0.5] the best start was its corner (2, -1), GCI 0.854;
# the best-conditioned sweeps keep the feet far from the rectangle.
robot: planar_4p
description: Paper test 1, sweeping a rectangle
path: {kind: raster, x: [-0.2675, 1.3325], y: [1.4, 0.2], rows: 40, points_per_row: 40}
initial: {d1: auto, d4: auto}
initial_search: {bounds: {d1: [-8.0, 8.0], d4: [-8.0, 8.0]}, grid: 17, refinements: 3}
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
