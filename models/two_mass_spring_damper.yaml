# Two-mass spring-damper chain: mass m1 tied to a wall by spring k1 and damper
# b1, mass m2 tied to m1 by spring k2 and damper b2, force F applied to m2.
#
# Reference system: the classic two-degree-of-freedom mass-spring-damper
# (e.g. Ogata, "System Dynamics", 4th ed., Pearson 2004, ch. 4; Karnopp,
# Margolis & Rosenberg, "System Dynamics", ch. 4), positions x1, x2:
#   m1 x1'' = -k1 x1 - b1 x1' + k2 (x2 - x1) + b2 (x2' - x1')
#   m2 x2'' =  F - k2 (x2 - x1) - b2 (x2' - x1')
# Bond graph: one 1-junction per mass velocity, a 0-junction for the force in
# the coupling, a 1-junction for the relative velocity v2 - v1 shared by k2 and
# b2. C elements take compliances 1/k.
#
# Expected state equations (p_m1 = m1 v1, q_k1 = x1, p_m2 = m2 v2, q_k2 = x2 - x1):
#   d p_m1/dt = -k1 q_k1 - (b1/m1) p_m1 + k2 q_k2 + b2 (p_m2/m2 - p_m1/m1)
#   d q_k1/dt = p_m1/m1
#   d p_m2/dt = F - k2 q_k2 - b2 (p_m2/m2 - p_m1/m1)
#   d q_k2/dt = p_m2/m2 - p_m1/m1
#   y:  y_v1 = p_m1/m1,  y_v2 = p_m2/m2,  Fc = k2 q_k2 + b2 (p_m2/m2 - p_m1/m1)
# Static check: for constant F, x1 = F/k1 and x2 - x1 = F/k2.
format: hybond/1
name: two_mass_spring_damper
description: two masses in series with springs and dampers, force on the outer mass

parameters:
  m1: {value: 1.0,  unit: kg,    description: inner mass}
  m2: {value: 0.5,  unit: kg,    description: outer mass}
  k1: {value: 100,  unit: N/m,   description: wall spring stiffness}
  k2: {value: 50,   unit: N/m,   description: coupling spring stiffness}
  b1: {value: 2,    unit: N s/m, description: wall damper}
  b2: {value: 1,    unit: N s/m, description: coupling damper}
  F0: {value: 1,    unit: N,     description: nominal applied force}

elements:
  F:    {type: Se, value: F0}     # input u: force on m2
  v1:   {type: "1"}               # velocity of m1
  m1:   {type: I, value: m1}
  k1:   {type: C, value: 1/k1}
  b1:   {type: R, value: b1}
  v2:   {type: "1"}               # velocity of m2
  m2:   {type: I, value: m2}
  c12:  {type: "0"}               # coupling force
  vrel: {type: "1"}               # relative velocity v2 - v1
  k2:   {type: C, value: 1/k2}
  b2:   {type: R, value: b2}
  y_v1: {type: Df}                # output: velocity of m1
  y_v2: {type: Df}                # output: velocity of m2
  Fc:   {type: De}                # output: coupling force

bonds:
  - F -> v2
  - v2 -> m2
  - v2 -> c12
  - c12 -> vrel
  - vrel -> k2
  - vrel -> b2
  - c12 -> v1
  - v1 -> m1
  - v1 -> k1
  - v1 -> b1
  - v1 -> y_v1
  - v2 -> y_v2
  - c12 -> Fc
