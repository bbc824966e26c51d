# Three laps of a circle with a hyper-redundant planar 8R chain (r = 6), starting at home
# (every joint 0.3 rad), whose tool is at the circle's angle-0 point; 400 points a lap, so
# that the targets repeat every lap.
robot: planar_8r
path: {kind: circle, center: [0.04148378, 1.52138596], radius: 0.3, laps: 3, points: 1201}
initial: {q1: 0.3, q2: 0.3, q3: 0.3, q4: 0.3, q5: 0.3, q6: 0.3}
solver: {method: adaptive}
