# Franka Emika Panda, 7 revolute joints, from its published (modified, Craig) DH
# parameters, flange included; position task (m = 3, r = 4).
# The constraints, coefficients, eliminated joints and home follow aej-gen --from-urdf's
# principle (docs/tutorials/adding-an-arm.md; codegen/design.py), as it writes them for
# robots/panda.urdf from panda_link0 to panda_link8: home is the posture of best-conditioned
# task Jacobian within the middle half of every joint's range; the eliminated joints
# parameterize the null space there best; each constraint is linear in every kept joint,
# its coefficients fixed where its rows span that null space.
name: panda_position
description: Franka Emika Panda, flange position task
joints: [q1, q2, q3, q4, q5, q6, q7]
task: [px, py, pz]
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
constraints:
  - (q1 + 0.4318831158) + f1_1*(q2 + 0.7764480756) + f1_2*(q3 + 0.007123950931) + f1_3*(q4 + 2.3213)
  - (q5 - 0.01922326864) + f2_1*(q2 + 0.7764480756) + f2_2*(q3 + 0.007123950931) + f2_3*(q4 + 2.3213)
  - (q6 - 0.925) + f3_1*(q2 + 0.7764480756) + f3_2*(q3 + 0.007123950931) + f3_3*(q4 + 2.3213)
  - (q7 - 0.4838203389) + f4_1*(q2 + 0.7764480756) + f4_2*(q3 + 0.007123950931) + f4_3*(q4 + 2.3213)
coefficients:
  f1_1: {range: [-2, 2], step: 0.5, fixed: 0.0007}   # on q2
  f1_2: {range: [-2, 2], step: 0.5, fixed: -0.6938}   # on q3
  f1_3: {range: [-2, 2], step: 0.5, fixed: 0}   # on q4
  f2_1: {range: [-2, 2], step: 0.5, fixed: -0.0012}   # on q2
  f2_2: {range: [-2, 2], step: 0.5, fixed: -0.42}   # on q3
  f2_3: {range: [-2, 2], step: 0.5, fixed: -0.0095}   # on q4
  f3_1: {range: [-2, 2], step: 0.5, fixed: -0.5189}   # on q2
  f3_2: {range: [-2, 2], step: 0.5, fixed: 0.0004}   # on q3
  f3_3: {range: [-2, 2], step: 0.5, fixed: -0.3274}   # on q4
  f4_1: {range: [-2, 2], step: 0.5, fixed: 0}   # on q2
  f4_2: {range: [-2, 2], step: 0.5, fixed: 0}   # on q3
  f4_3: {range: [-2, 2], step: 0.5, fixed: 0}   # on q4
conditioning:
  eliminate: [q1, q5, q6, q7]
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
  home: {q1: -0.4318831158, q2: -0.7764480756, q3: -0.007123950931, q4: -2.3213, q5: 0.01922326864, q6: 0.925, q7: 0.4838203389}
  singular: {q1: 0.0, q2: 0.0, q3: 0.0, q4: 0.0, q5: 0.0, q6: 2.4533237880605, q7: 0.0}   # position Jacobian of rank 2 (found numerically)
