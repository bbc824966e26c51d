# The circle is centred at the flange's position at home; the start is solved from home.
# Three laps of a horizontal circle of radius 0.1 m with the Panda's flange (r = 4); 400
# points a lap, so that the targets repeat every lap.
robot: panda_position
path: {kind: circle, center: [0.2078, -0.0954, 0.5705], radius: 0.1, laps: 3, points: 1201}
solver: {method: adaptive}
