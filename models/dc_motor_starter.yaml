# A DC motor started through a two-step starting resistor: three modes, four
# sensors, two of which read the supply voltage directly.
#
# Reference system: the resistance starter of a DC motor (Chapman, "Electric
# Machinery Fundamentals", 5th ed., McGraw-Hill 2012, section 9.8: sections
# of a series starting resistor are shorted out one after the other as the
# speed builds up, and put back when the motor stops), on the armature-
# controlled motor of Franklin, Powell & Emami-Naeini (2015, section 2.3).
# The supply is a controlled 24 V source with an internal resistance Rs; the
# load a viscous drag (a fan, linearised).
#
# Bond graph: the loop current i runs through Rs (1-junction j_s), the supply
# terminal node (0-junction n_s, sensor vs), the starter (1-junction j_st with
# two 0-junctions st1, st2: each a resistor R1, R2 in parallel with a
# bypass contactor, a switched 1-junction with one bond: on it shorts its
# resistor, off it carries no current), the motor terminal node (0-junction
# n_t, sensor vt) and the armature (Ra, La, current sensor i); the gyrator K
# drives the shaft (J, b, speed sensor w).
#
# Modes: start1 (both resistors in), start2 (R1 shorted), run (both shorted).
# Automaton: start1 -> start2 at w >= 45 rad/s, start2 -> run at w >= 90
# rad/s; back to start1 when the motor has slowed below 20 rad/s (run or
# start2), ready for the next start.
#
# Expected state equations (co-energy states f_La = i, f_J = w), with
# Rtot = Rs + Rst + Ra and Rst = R1 + R2 (start1), R2 (start2), 0 (run):
#   La di/dt = U - Rtot i - K w
#   J  dw/dt = K i - b w
#   y: i, w, vs = U - Rs i, vt = U - (Rs + Rst) i
#   C = [[1, 0], [0, 1], [-Rs, 0], [-(Rs + Rst), 0]],  D = [0, 0, 1, 1]^T
# Transfer functions: den = (La s + Rtot)(J s + b) + K^2;
#   i/U = (J s + b)/den, w/U = K/den, vs/U = 1 - Rs (J s + b)/den,
#   vt/U = 1 - (Rs + Rst)(J s + b)/den.
# Equilibria at 24 V: start1 w -> 61 rad/s, start2 104 rad/s, run 160 rad/s,
# so each step is left at its threshold; at 0 V the motor brakes to rest.
#
# What it exercises: three modes (a majority vote over modes, not a pair), an
# even number of outputs (4), C != I (4 x 2) and D != 0 (vs, vt read the input
# directly); in run mode vs and vt are the same signal.
format: hybond/1
name: dc_motor_starter
description: DC motor with a two-step starting resistor, four sensors

parameters:
  U0: {value: 24,     unit: V,       description: supply voltage}
  Rs: {value: 0.05,   unit: ohm,     description: supply internal resistance}
  R1: {value: 0.8,    unit: ohm,     description: first starter section}
  R2: {value: 0.4,    unit: ohm,     description: second starter section}
  Ra: {value: 0.2,    unit: ohm,     description: armature resistance}
  La: {value: 5.0e-3, unit: H,       description: armature inductance}
  K:  {value: 0.1,    unit: V s/rad, description: motor constant (back-emf = torque constant)}
  J:  {value: 0.02,   unit: kg m^2,  description: rotor and load inertia}
  b:  {value: 0.02,   unit: N m s,   description: "load drag, linearised"}

elements:
  U:     {type: Se, value: U0}         # input: supply voltage (EMF)
  j_s:   {type: "1"}                   # loop current through the supply
  Rs:    {type: R, value: Rs}
  n_s:   {type: "0"}                   # supply terminals
  j_st:  {type: "1"}                   # loop current through the starter
  st1:   {type: "0"}                   # voltage across starter section 1
  R1:    {type: R, value: R1}
  byp1:  {type: "1", switch: true}     # contactor shorting R1
  st2:   {type: "0"}                   # voltage across starter section 2
  R2:    {type: R, value: R2}
  byp2:  {type: "1", switch: true}     # contactor shorting R2
  n_t:   {type: "0"}                   # motor terminals
  j_el:  {type: "1"}                   # armature current i
  Ra:    {type: R, value: Ra}
  La:    {type: I, value: La}
  motor: {type: GY, value: K}
  j_m:   {type: "1"}                   # shaft speed w
  J:     {type: I, value: J}
  b:     {type: R, value: b}
  i:     {type: Df}                    # y1: armature current
  w:     {type: Df}                    # y2: speed
  vs:    {type: De}                    # y3: supply terminal voltage
  vt:    {type: De}                    # y4: motor terminal voltage

bonds:
  - U -> j_s
  - j_s -> Rs
  - j_s -> n_s
  - n_s -> j_st
  - j_st -> st1
  - st1 -> R1
  - st1 -> byp1
  - j_st -> st2
  - st2 -> R2
  - st2 -> byp2
  - j_st -> n_t
  - n_t -> j_el
  - j_el -> Ra
  - j_el -> La
  - j_el -> motor
  - motor -> j_m
  - j_m -> J
  - j_m -> b
  - j_el -> i
  - j_m -> w
  - n_s -> vs
  - n_t -> vt

modes:
  start1: {off: [byp1, byp2], description: "both starter sections in"}
  start2: {off: [byp2], description: "R1 shorted, R2 in"}
  run:    {description: "both sections shorted"}

automaton:
  initial: start1
  transitions:
    - {from: start1, to: start2, when: "w >= 45"}
    - {from: start2, to: run,    when: "w >= 90"}
    - {from: start2, to: start1, when: "w <= 20"}
    - {from: run,    to: start1, when: "w <= 20"}
