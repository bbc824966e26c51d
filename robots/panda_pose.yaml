# Franka Emika Panda, 7 revolute joints, from its published (modified, Craig) DH
# parameters, flange included; full pose task (m = 6, r = 1): position and the
# orientation relative to the home orientation (see docs/reference/robot-file.md, "Serial chains").
# The constraints, coefficients, eliminated joints and home follow aej-gen --from-urdf's
# principle (docs/tutorials/adding-an-arm.md; codegen/design.py), as it writes them for
# robots/panda.urdf from panda_link0 to panda_link8: home is the posture of best-conditioned
# task Jacobian within the middle half of every joint's range; the eliminated joints
# parameterize the null space there best; each constraint is linear in every kept joint,
# its coefficients fixed where its rows span that null space.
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
constraints:
  - (q1 + 0.579476083) + f1_1*(q2 - 0.7959266904) + f1_2*(q3 - 0.06890440045) + f1_3*(q4 + 2.3213) + f1_4*(q5 - 0.09567244208) + f1_5*(q6 - 0.925) + f1_6*(q7 + 0.4834782218)
coefficients:
  f1_1: {range: [-2, 2], step: 0.5, fixed: -0.0456}   # on q2
  f1_2: {range: [-2, 2], step: 0.5, fixed: -0.7572}   # on q3
  f1_3: {range: [-2, 2], step: 0.5, fixed: 0.0167}   # on q4
  f1_4: {range: [-2, 2], step: 0.5, fixed: 0.0874}   # on q5
  f1_5: {range: [-2, 2], step: 0.5, fixed: -0.0635}   # on q6
  f1_6: {range: [-2, 2], step: 0.5, fixed: -0.6596}   # on q7
conditioning:
  eliminate: [q1]
limits:
  q1: [-2.8973, 2.8973]
  q2: [-1.7628, 1.7628]
  q3: [-2.8973, 2.8973]
  q4: [-3.0718, -0.0698]
  q5: [-2.8973, 2.8973]
  q6: [-0.0175, 3.7525]
  q7: [-2.8973, 2.8973]
velocity_limits: {q1: 2.175, q2: 2.175, q3: 2.175, q4: 2.175, q5: 2.61, q6: 2.61, q7: 2.61}   # rad/s: the URDF's <limit velocity>
acceleration_limits: {q1: 15, q2: 7.5, q3: 10, q4: 12.5, q5: 15, q6: 20, q7: 20}   # rad/s^2: Franka's datasheet
configurations:
  home: {q1: -0.579476083, q2: 0.7959266904, q3: 0.06890440045, q4: -2.3213, q5: 0.09567244208, q6: 0.925, q7: -0.4834782218}
  singular: {q1: 0.0, q2: 0.0, q3: 0.0, q4: 0.0, q5: 0.0, q6: 2.4533237880605, q7: 0.0}   # position Jacobian of rank 2 (found numerically)
