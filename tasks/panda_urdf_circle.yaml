# The circle is centred at the flange's position at home; the start is solved from home.
# The Panda circle of panda_position_circle.yaml, with the Panda built from its URDF.
robot: panda_urdf
path: {kind: circle, center: [0.2078, -0.0954, 0.5705], radius: 0.1, laps: 3, points: 1201}
solver: {method: adaptive}
