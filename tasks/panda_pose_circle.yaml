# The circle is centred at the flange's position at home; the start is solved from home.
# Three laps of a horizontal circle of radius 0.1 m with the Panda's flange, keeping the
# home orientation (orientation error coordinates 0; r = 1); 400 points a lap, so that the
# targets repeat every lap.
robot: panda_pose
path: {kind: circle, center: [0.2176, -0.0995, 0.1052, 0.0, 0.0, 0.0], radius: 0.1, laps: 3, points: 1201}
solver: {method: adaptive}
