# A planar serial 3R arm with a position task (m = 2, r = 1), from its DH table.
name: planar_3r
description: Planar serial 3R arm, position task
parameters: {l1: 1.0, l2: 0.8, l3: 0.6}
joints: [q1, q2, q3]
task: [px, py]
chain:
  convention: standard
  links:
    - {a: l1, joint: q1}
    - {a: l2, joint: q2}
    - {a: l3, joint: q3}
  position: [px, py]
constraints:    # keep the wrist near its middle, weighed against the shoulder
  - ((q3 - 0.5)/2)**2 + f1*((q1 - 0.0)/3)**2
coefficients:
  f1: {range: [-4, 4], step: 0.5, fixed: 1}
limits:
  q1: [-3.1416, 3.1416]
  q2: [-2.6, 2.6]
  q3: [-2.6, 2.6]
configurations:
  home: {q1: 0.3, q2: 0.9, q3: 0.8}
  singular: {q1: 0.3, q2: 0.0, q3: 0.0}     # stretched: J_q loses rank
