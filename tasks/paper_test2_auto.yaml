# The paper's test 2 (Section 4.2.2), as tasks/paper_test2.yaml, but with the start
# posture searched: d1 and d4 are chosen in the bounds below (d3, d6 solved at the
# first target) for the best GCI of the whole task.
robot: planar_4p
description: Paper test 2, twelve laps of a circle
path: {kind: circle, center: [0.5325, 0.8], radius: 0.5, laps: 12, points: 4000}
initial: {d1: auto, d4: auto}
initial_search: {bounds: {d1: [0.5, 2.0], d4: [-1.0, 0.5]}, grid: 5, refinements: 2}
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
    fixed: {gci: 0.30633, time_per_point_s: 3.5e-4}
    adaptive-grid: {gci: 0.99978, ci_min: 0.88324, ci_max: 1.0, time_per_point_s: 1.0e-3}
