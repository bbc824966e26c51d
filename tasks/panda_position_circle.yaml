# Three laps of a horizontal circle of radius 0.1 m with the Panda's flange (r = 4); 400
# points a lap, so that the targets repeat every lap.
robot: panda_position
path: {kind: circle, center: [0.35, 0.0, 0.55], radius: 0.1, laps: 3, points: 1201}
initial: {q1: 0.0, q3: 0.0, q5: 0.0, q7: 0.785398}
solver: {method: adaptive}
