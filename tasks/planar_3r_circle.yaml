# Three laps of a circle with the planar 3R arm (r = 1); q1 given, q2, q3 solved; 200
# points a lap, so that the targets repeat every lap.
robot: planar_3r
path: {kind: circle, center: [0.9, 1.2], radius: 0.3, laps: 3, points: 601}
initial: {q1: 0.3}
solver: {method: adaptive}
