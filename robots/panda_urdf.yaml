# Franka Emika Panda from its URDF (robots/panda.urdf, Franka's published joint
# origins, axes and limits), flange position task (m = 3, r = 4): the same robot,
# constraints and configurations as panda_position, which is built from the DH table.
# The constraints, coefficients, eliminated joints and home follow aej-gen --from-urdf's
# principle (docs/tutorials/adding-an-arm.md; codegen/design.py), as it writes them for
# robots/panda.urdf from panda_link0 to panda_link8: home is the posture of best-conditioned
# task Jacobian within the middle half of every joint's range; the eliminated joints
# parameterize the null space there best; each constraint is linear in every kept joint,
# its coefficients fixed where its rows span that null space.
name: panda_urdf
description: Franka Emika Panda from its URDF, flange position task
joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
task: [px, py, pz]
chain:          # the joints from the base link to the flange, from the URDF
  urdf: panda.urdf
  base: panda_link0
  tip: panda_link8
  position: [px, py, pz]
constraints:
  - (panda_joint1 + 0.4318831158) + f1_1*(panda_joint2 + 0.7764480756) + f1_2*(panda_joint3 + 0.007123950931) + f1_3*(panda_joint4 + 2.3213)
  - (panda_joint5 - 0.01922326864) + f2_1*(panda_joint2 + 0.7764480756) + f2_2*(panda_joint3 + 0.007123950931) + f2_3*(panda_joint4 + 2.3213)
  - (panda_joint6 - 0.925) + f3_1*(panda_joint2 + 0.7764480756) + f3_2*(panda_joint3 + 0.007123950931) + f3_3*(panda_joint4 + 2.3213)
  - (panda_joint7 - 0.4838203389) + f4_1*(panda_joint2 + 0.7764480756) + f4_2*(panda_joint3 + 0.007123950931) + f4_3*(panda_joint4 + 2.3213)
coefficients:
  f1_1: {range: [-2, 2], step: 0.5, fixed: 0.0007}   # on panda_joint2
  f1_2: {range: [-2, 2], step: 0.5, fixed: -0.6938}   # on panda_joint3
  f1_3: {range: [-2, 2], step: 0.5, fixed: 0}   # on panda_joint4
  f2_1: {range: [-2, 2], step: 0.5, fixed: -0.0012}   # on panda_joint2
  f2_2: {range: [-2, 2], step: 0.5, fixed: -0.42}   # on panda_joint3
  f2_3: {range: [-2, 2], step: 0.5, fixed: -0.0095}   # on panda_joint4
  f3_1: {range: [-2, 2], step: 0.5, fixed: -0.5189}   # on panda_joint2
  f3_2: {range: [-2, 2], step: 0.5, fixed: 0.0004}   # on panda_joint3
  f3_3: {range: [-2, 2], step: 0.5, fixed: -0.3274}   # on panda_joint4
  f4_1: {range: [-2, 2], step: 0.5, fixed: 0}   # on panda_joint2
  f4_2: {range: [-2, 2], step: 0.5, fixed: 0}   # on panda_joint3
  f4_3: {range: [-2, 2], step: 0.5, fixed: 0}   # on panda_joint4
conditioning:
  eliminate: [panda_joint1, panda_joint5, panda_joint6, panda_joint7]
velocity_limits: {panda_joint1: 2.175, panda_joint2: 2.175, panda_joint3: 2.175, panda_joint4: 2.175, panda_joint5: 2.61, panda_joint6: 2.61, panda_joint7: 2.61}   # rad/s: the URDF's <limit velocity>
acceleration_limits: {panda_joint1: 15, panda_joint2: 7.5, panda_joint3: 10, panda_joint4: 12.5, panda_joint5: 15, panda_joint6: 20, panda_joint7: 20}   # rad/s^2: Franka's datasheet
configurations:
  home: {panda_joint1: -0.4318831158, panda_joint2: -0.7764480756, panda_joint3: -0.007123950931, panda_joint4: -2.3213, panda_joint5: 0.01922326864, panda_joint6: 0.925, panda_joint7: 0.4838203389}
  singular: {panda_joint1: 0.0, panda_joint2: 0.0, panda_joint3: 0.0, panda_joint4: 0.0, panda_joint5: 0.0, panda_joint6: 2.4533237880605, panda_joint7: 0.0}   # position Jacobian of rank 2 (found numerically)
