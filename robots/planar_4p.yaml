# The planar 4-DOF redundant robot of the paper's case study (Section 4, Fig. 3):
# two legs O_b-B-E and O_b-A-B-E driven by four prismatic pairs d1, d3, d4, d6;
# the task is the position E = (x, y) of the pin at E.
name: planar_4p
description: Planar closed-chain robot with four P-pairs (paper, Section 4)
joints: [d1, d3, d4, d6]
task: [x, y]
closure:        # F(x, q) = 0 in the form whose Jacobians are the paper's N and M (Eq. 23)
  - x*(d1 - d4) - (d1**2 - d3**2 - d4**2 + d6**2)/2
  - y**2*(d1 - d4)**2 - d3**2*(d1 - d4)**2 + ((d1 - d4)**2 + d3**2 - d6**2)**2/4
forward:        # Eqs. (20)-(21), branch y > 0
  x: (d1**2 - d3**2 - d4**2 + d6**2)/(2*(d1 - d4))
  y: sqrt(d6**2 - (x - d4)**2)
constraints:    # Eqs. (24)-(25) divided by f1, f3; their rows are Eq. (30)'s
  - (d1**2 + f4*d4**2)/2
  - (d3**2 + f6*d6**2)/2
coefficients:   # the paper's box [-4, 4]; fixed values of its Tables 3-4
  f4: {range: [-4, 4], step: 0.5, fixed: 1}
  f6: {range: [-4, 4], step: 0.5, fixed: -1}
conditioning:
  eliminate: [d1, d3]   # CI of the reduced matrix of Eq. (31), the Schur complement
configurations:
  home: {d1: 1.065, d3: 1.0, d4: 0.0, d6: 1.0}          # Fig. 4's d1, d4
  feasible: {d1: -0.74, d3: 2.0, d4: 1.0, d6: 2.0}      # footnote 1's posture
  singular: {d1: 1.0, d3: 1.0, d4: 1.0, d6: 1.0}        # type III: d1 - d4 = 0
workspace:      # joint ranges sampled for workspace plots (Fig. 4: 0 < d3, d6 < 2);
  d3: [0, 2]    # the paper states no joint limits
  d6: [0, 2]
drawing:        # Fig. 3: the base line O-B, the legs A-E (d6) and B-E (d3), feet at A = d4, B = d1
  points: {O: [0, 0], A: [d4, 0], B: [d1, 0], E: [x, y]}
  links: [[O, A], [O, B], [A, E], [B, E]]
