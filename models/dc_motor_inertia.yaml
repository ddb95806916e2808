# Armature-controlled DC motor driving an inertia with viscous friction and a
# load torque.
#
# Reference system: University of Michigan "Control Tutorials for MATLAB and
# Simulink" (CTMS), DC Motor Speed: System Modeling, with its parameters
#   J = 0.01 kg m^2, b = 0.1 N m s, K = 0.01 (V s/rad = N m/A), R = 1 ohm, L = 0.5 H:
#   J dw/dt = K i - b w - TL,    L di/dt = V - R i - K w.
# The motor is a gyrator of ratio K (e_in = K f_out: back-emf K w;
# e_out = K f_in: torque K i). The load torque TL is an effort source drawing
# power from the shaft (bond j_mech -> TL), so it enters with a minus sign.
#
# Expected state equations (energy states p_La = La i, p_J = J w):
#   d p_La/dt = V - (Ra/La) p_La - (K/J) p_J
#   d p_J/dt  = (K/La) p_La - (b/J) p_J - TL
#   y:  i = p_La/La,  omega = p_J/J
# Inputs u = [V, TL]. Transfer function omega/V = K / ((J s + b)(La s + Ra) + K^2)
# (CTMS: 0.01 / (0.005 s^2 + 0.06 s + 0.1001)).
format: hybond/1
name: dc_motor_inertia
description: armature-controlled DC motor with an inertia load (CTMS DC motor speed)

parameters:
  Ra: {value: 1,    unit: ohm,     description: armature resistance}
  La: {value: 0.5,  unit: H,       description: armature inductance}
  K:  {value: 0.01, unit: V s/rad, description: motor constant (back-emf = torque constant)}
  J:  {value: 0.01, unit: kg m^2,  description: rotor + load inertia}
  b:  {value: 0.1,  unit: N m s,   description: viscous friction}
  V0: {value: 1,    unit: V,       description: nominal armature voltage}

elements:
  V:      {type: Se, value: V0}    # input u1: armature voltage
  j_el:   {type: "1"}              # common current i
  Ra:     {type: R, value: Ra}
  La:     {type: I, value: La}
  motor:  {type: GY, value: K}
  j_mech: {type: "1"}              # common speed omega
  J:      {type: I, value: J}
  b:      {type: R, value: b}
  TL:     {type: Se}               # input u2: load torque (nominal 0)
  i:      {type: Df}               # output y1: current
  omega:  {type: Df}               # output y2: speed

bonds:
  - V -> j_el
  - j_el -> Ra
  - j_el -> La
  - j_el -> motor
  - motor -> j_mech
  - j_mech -> J
  - j_mech -> b
  - j_mech -> TL
  - j_el -> i
  - j_mech -> omega
