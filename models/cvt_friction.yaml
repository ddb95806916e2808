# A drive through a continuously variable transmission with Coulomb friction:
# a motor torque T (source) on a shaft of inertia J1 and viscous loss b1, a
# transmission whose ratio n = n0 (1 + a r) follows a command signal r (MTF,
# bond in -> out: T1 = n T2, w2 = n w1), a compliant output shaft (stiffness
# kt, twist th) and a load of inertia J2 with smoothed Coulomb and viscous
# friction Fc tanh(w2/w0) + b2 w2.
#
# Reference system: a geared drive with a compliant output shaft (Karnopp,
# Margolis & Rosenberg, "System Dynamics", ch. 4 and 12 for the MTF and the
# friction law). Expected state equations (co-energy states w1, kt th, w2):
#   J1 w1' = T - b1 w1 - n kt th
#   th'    = n w1 - w2
#   J2 w2' = kt th - Fc tanh(w2/w0) - b2 w2
#
# (The shaft compliance keeps both inertias states: rigidly coupled through a
# varying ratio, the load inertia would be in derivative causality and its
# momentum would need the derivative of the command.)
# Nonlinear: an MTF modulated by a signal, a friction law.
format: hybond/1
name: cvt_friction
description: drive through a variable-ratio transmission with Coulomb friction
parameters:
  J1: {value: 0.01, unit: kg m^2}
  b1: {value: 0.002, unit: N m s}
  n0: {value: 2.0, description: nominal ratio w1/w2}
  a: {value: 0.5, description: ratio per unit command}
  J2: {value: 0.2, unit: kg m^2}
  Fc: {value: 0.3, unit: N m, description: Coulomb friction torque}
  w0: {value: 0.05, unit: rad/s, description: smoothing speed of the Coulomb law}
  b2: {value: 0.01, unit: N m s}
  kt: {value: 5.0, unit: N m/rad}
signals:
  r: {description: transmission command}
elements:
  T: {type: Se, value: 0.5, description: motor torque}
  j1: {type: "1"}
  shaft: {type: I, value: J1}
  loss: {type: R, value: b1}
  w1: {type: Df, unit: rad/s}
  cvt: {type: MTF, value: "n0*(1 + a*r)"}
  j0: {type: "0"}
  torsion: {type: C, value: 1/kt}
  j2: {type: "1"}
  load: {type: I, value: J2}
  friction: {type: R, law: "e = Fc*tanh(f/w0) + b2*f"}
  w2: {type: Df, unit: rad/s}
bonds:
  - T -> j1
  - j1 -> shaft
  - j1 -> loss
  - j1 -> w1
  - j1 -> cvt
  - cvt -> j0
  - j0 -> torsion
  - j0 -> j2
  - j2 -> load
  - j2 -> friction
  - j2 -> w2
