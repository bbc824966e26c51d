# The Panda circle of panda_position_circle.yaml, with the Panda built from its URDF.
robot: panda_urdf
path: {kind: circle, center: [0.35, 0.0, 0.55], radius: 0.1, laps: 3, points: 1201}
initial: {panda_joint1: 0.0, panda_joint3: 0.0, panda_joint5: 0.0, panda_joint7: 0.785398}
solver: {method: adaptive}
