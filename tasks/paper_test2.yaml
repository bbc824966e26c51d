# The paper's test 2 (Section 4.2.2): 12 counter-clockwise laps of the circle of
# radius 0.5 about (0.5325, 0.8), 4000 points; from Fig. 4's posture d1 = 1.065, d4 = 0.
robot: planar_4p
description: Paper test 2, twelve laps of a circle
path: {kind: circle, center: [0.5325, 0.8], radius: 0.5, laps: 12, points: 4000}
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
    fixed: {gci: 0.30633, time_per_point_s: 3.5e-4}
    adaptive-grid: {gci: 0.99978, ci_min: 0.88324, ci_max: 1.0, time_per_point_s: 1.0e-3}
