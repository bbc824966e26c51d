# Franka Emika Panda, 7 revolute joints, from its published (modified, Craig) DH
# parameters, flange included; full pose task (m = 6, r = 1): position and the
# orientation relative to the home orientation (see README, "Serial chains").
name: panda_pose
description: Franka Emika Panda, flange pose task (position and orientation)
joints: [q1, q2, q3, q4, q5, q6, q7]
task: [px, py, pz, ox, oy, oz]
chain:
  convention: modified
  links:
    - {a: 0, alpha: 0, d: 0.333, joint: q1}
    - {a: 0, alpha: -pi/2, d: 0, joint: q2}
    - {a: 0, alpha: pi/2, d: 0.316, joint: q3}
    - {a: 0.0825, alpha: pi/2, d: 0, joint: q4}
    - {a: -0.0825, alpha: -pi/2, d: 0.384, joint: q5}
    - {a: 0, alpha: pi/2, d: 0, joint: q6}
    - {a: 0.088, alpha: pi/2, d: 0, joint: q7}
  tool: {d: 0.107}
  position: [px, py, pz]
  orientation: [ox, oy, oz]
  reference: home
constraints:    # a normalized q4, weighed against joint-limit basis functions ((q - q_mid)/range)^2
  - (q4 + 1.5708)/3.002 + f1*((q1 - 0.0)/5.7946)**2 + f2*((q2 - 0.0)/3.5256)**2 + f3*((q6 - 1.8675)/3.77)**2
coefficients:
  f1: {range: [-4, 4], step: 0.5, fixed: 1}
  f2: {range: [-4, 4], step: 0.5, fixed: 1}
  f3: {range: [-4, 4], step: 0.5, fixed: 1}
conditioning:
  eliminate: [q4]
limits:
  q1: [-2.8973, 2.8973]
  q2: [-1.7628, 1.7628]
  q3: [-2.8973, 2.8973]
  q4: [-3.0718, -0.0698]
  q5: [-2.8973, 2.8973]
  q6: [-0.0175, 3.7525]
  q7: [-2.8973, 2.8973]
configurations:
  home: {q1: 0.0, q2: -0.785398, q3: 0.0, q4: -2.356194, q5: 0.0, q6: 1.570796, q7: 0.785398}
  singular: {q1: 0.0, q2: 0.0, q3: 0.0, q4: 0.0, q5: 0.0, q6: 2.4533237880605, q7: 0.0}   # position Jacobian of rank 2 (found numerically)
