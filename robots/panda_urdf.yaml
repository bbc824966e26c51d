# Franka Emika Panda from its URDF (robots/panda.urdf, Franka's published joint
# origins, axes and limits), flange position task (m = 3, r = 4): the same robot,
# constraints and configurations as panda_position, which is built from the DH table.
name: panda_urdf
description: Franka Emika Panda from its URDF, flange position task
joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
task: [px, py, pz]
chain:          # the joints from the base link to the flange, from the URDF
  urdf: panda.urdf
  base: panda_link0
  tip: panda_link8
  position: [px, py, pz]
constraints:    # a normalized joint, weighed against joint-limit basis functions ((q - q_mid)/range)^2
  - (panda_joint3 - 0.0)/5.7946 + f1*((panda_joint1 - 0.0)/5.7946)**2
  - (panda_joint5 - 0.0)/5.7946 + f2*((panda_joint2 - 0.0)/3.5256)**2
  - (panda_joint6 - 1.8675)/3.77 + f3*((panda_joint4 + 1.5708)/3.002)**2
  - (panda_joint7 - 0.0)/5.7946 + f4*((panda_joint2 - 0.0)/3.5256)**2
coefficients:
  f1: {range: [-4, 4], step: 1, fixed: 1}
  f2: {range: [-4, 4], step: 1, fixed: 1}
  f3: {range: [-4, 4], step: 1, fixed: 1}
  f4: {range: [-4, 4], step: 1, fixed: 1}
conditioning:   # panda_joint7 does not move the flange and the arm is planar at home: keep panda_joint1, panda_joint2, panda_joint4
  eliminate: [panda_joint3, panda_joint5, panda_joint6, panda_joint7]
configurations:
  home: {panda_joint1: 0.0, panda_joint2: -0.785398, panda_joint3: 0.0, panda_joint4: -2.356194, panda_joint5: 0.0, panda_joint6: 1.570796, panda_joint7: 0.785398}
  singular: {panda_joint1: 0.0, panda_joint2: 0.0, panda_joint3: 0.0, panda_joint4: 0.0, panda_joint5: 0.0, panda_joint6: 2.4533237880605, panda_joint7: 0.0}   # position Jacobian of rank 2 (found numerically)
