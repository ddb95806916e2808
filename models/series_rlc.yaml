# Series RLC circuit driven by a voltage source (the example of hybond issue 2).
#
# Reference system: Kirchhoff's voltage law around the loop,
#   U = R1 i + L1 di/dt + q/C1,   i = dq/dt
# (any circuits text, e.g. Karnopp, Margolis & Rosenberg, "System Dynamics",
# 5th ed., Wiley 2012, ch. 3). All four elements share the loop current: one
# 1-junction.
#
# Expected state equations (energy states p_L1 = L1 i, q_C1 = charge):
#   d p_L1/dt = U - (R1/L1) p_L1 - q_C1/C1
#   d q_C1/dt = p_L1/L1
#   y:  i = p_L1/L1
# Matrices: A = [[-R1/L1, -1/C1], [1/L1, 0]], B = [[1], [0]], C = [[1/L1, 0]], D = [[0]].
# Transfer function i/U = C1 s / (L1 C1 s^2 + R1 C1 s + 1);
# natural frequency 1/sqrt(L1 C1) = 100 rad/s, damping R1/2 sqrt(C1/L1) = 0.5.
format: hybond/1
name: series_rlc
description: series RLC driven by a voltage source

parameters:
  R1:  {value: 10,   unit: ohm, description: series resistance}
  L1:  {value: 0.1,  unit: H,   description: inductance}
  C1:  {value: 1e-3, unit: F,   description: capacitance}
  U0:  {value: 12,   unit: V,   description: nominal source voltage}
  tau: {value: L1/R1, unit: s,  description: inductive time constant (informative)}

elements:
  U:  {type: Se, value: U0}   # input u
  j1: {type: "1"}             # common current i
  R1: {type: R, value: R1}
  L1: {type: I, value: L1}
  C1: {type: C, value: C1}
  i:  {type: Df}              # output y: loop current

bonds:
  - U -> j1
  - j1 -> R1
  - j1 -> L1
  - j1 -> C1
  - j1 -> i                   # activated bond: no power
