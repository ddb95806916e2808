# A DC motor drives a load shaft through a centrifugal clutch.
#
# Reference system: the armature-controlled DC motor (Ra, La, K: e.g. Franklin,
# Powell & Emami-Naeini, "Feedback Control of Dynamic Systems", 7th ed., 2015,
# section 2.3) and a clutch as a switched junction between two rotating
# inertias (Mosterman & Biswas, "A theory of discontinuities in physical system
# models", J. Franklin Inst. 335B(3), 1998: the engaged clutch makes the two
# inertias one body; Karnopp, Margolis & Rosenberg, "System Dynamics", 5th ed.,
# 2012, ch. 5 on derivative causality). Values are of a small 24 V motor; the
# load is a viscous drag (a fan or pump, linearised).
#
# Bond graph: the motor shaft (J1, b1) and the load shaft (J2, b2) are
# 1-junctions joined by the clutch, a switched 0-junction with two bonds:
# engaged it passes the common torque and equates the speeds (w1 = w2);
# open it carries no torque and the shafts are independent.
# Automaton (a centrifugal clutch): engage when w1 >= 350 rad/s, open when
# w1 <= 250 rad/s.
#
# Expected state equations (co-energy states f_La = i, f_J1 = w1, f_J2 = w2):
#   open:     La di/dt   = V - Ra i - K w1
#             J1 dw1/dt  = K i - b1 w1
#             J2 dw2/dt  = -b2 w2
#             y: i, w1, w2 (C = I, D = 0)
#   engaged:  J2 is in derivative causality (w2 = w1), states (i, w1):
#             La di/dt   = V - Ra i - K w1
#             (J1 + J2) dw1/dt = K i - (b1 + b2) w1
#             y: i, w1, w2 = w1 (C = [[1, 0], [0, 1], [0, 1]], D = 0)
# Transfer functions w/V: open  w1 = K/((La s + Ra)(J1 s + b1) + K^2), w2 = 0;
#   engaged  w1 = w2 = K/((La s + Ra)((J1 + J2) s + b1 + b2) + K^2).
# Equilibria at 24 V: open w1 -> 470 rad/s, engaged w1 -> 338 rad/s (> 250:
# it stays engaged); at 6 V both are below 250 rad/s, so the clutch opens.
# At engagement the angular momentum J1 w1 + J2 w2 is kept (a plastic impact):
# w1 drops from 350 rad/s to (J1 350 + J2 w2)/(J1 + J2) >= 280 rad/s.
#
# What it exercises: decoupling when open (w2 sees only the coasting load,
# i and w1 never see it), and a mode with a storage element in derivative
# causality, so the modes have different state sets (3 and 2 states) and the
# state jumps at engagement.
format: hybond/1
name: drivetrain_clutch
description: DC motor and load shaft joined by a centrifugal clutch

parameters:
  V0: {value: 24,     unit: V,       description: supply voltage}
  Ra: {value: 0.5,    unit: ohm,     description: armature resistance}
  La: {value: 2.0e-3, unit: H,       description: armature inductance}
  K:  {value: 0.05,   unit: V s/rad, description: motor constant (back-emf = torque constant)}
  J1: {value: 2.0e-3, unit: kg m^2,  description: motor rotor and clutch drum}
  b1: {value: 1.0e-4, unit: N m s,   description: motor bearing friction}
  J2: {value: 5.0e-4, unit: kg m^2,  description: load shaft}
  b2: {value: 2.0e-3, unit: N m s,   description: "load drag, linearised"}

elements:
  V:      {type: Se, value: V0}        # input: armature voltage
  j_el:   {type: "1"}                  # common current i
  Ra:     {type: R, value: Ra}
  La:     {type: I, value: La}
  motor:  {type: GY, value: K}
  j_m:    {type: "1"}                  # motor shaft speed w1
  J1:     {type: I, value: J1}
  b1:     {type: R, value: b1}
  clutch: {type: "0", switch: true}    # common torque when engaged
  j_l:    {type: "1"}                  # load shaft speed w2
  J2:     {type: I, value: J2}
  b2:     {type: R, value: b2}
  i:      {type: Df}                   # y1: armature current
  w1:     {type: Df}                   # y2: motor speed
  w2:     {type: Df}                   # y3: load speed

bonds:
  - V -> j_el
  - j_el -> Ra
  - j_el -> La
  - j_el -> motor
  - motor -> j_m
  - j_m -> J1
  - j_m -> b1
  - j_m -> clutch
  - clutch -> j_l
  - j_l -> J2
  - j_l -> b2
  - j_el -> i
  - j_m -> w1
  - j_l -> w2

modes:
  open:    {off: [clutch], description: "clutch open, shafts independent"}
  engaged: {description: "clutch engaged, shafts rigidly coupled"}

automaton:
  initial: open
  transitions:
    - {from: open,    to: engaged, when: "w1 >= 350"}
    - {from: engaged, to: open,    when: "w1 <= 250"}
