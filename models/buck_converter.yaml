# DC-DC buck converter with hysteretic (bang-bang) current-mode control.
#
# Reference system: the ideal-switch buck converter (Erickson & Maksimovic,
# "Fundamentals of Power Electronics", 2nd ed., Kluwer 2001, ch. 2: inductor
# volt-second balance, V = D Vin in continuous conduction), modelled as a
# hybrid bond graph with the transistor and the diode as switched
# 1-junctions (Mosterman & Biswas 1998; Buisson, Cormerais & Richard, "Analysis
# of the bond graph model of hybrid physical systems with ideal switches",
# Proc. IMechE I 216, 2002). Hysteretic current-mode control, as in LED and
# battery-charger drivers: the transistor turns off when the inductor current
# reaches 1.25 A and on again when it falls to 0.75 A (a 1 A mean, +/- 25 %
# ripple); the diode conducts whenever the transistor is off (continuous
# conduction: the valley current stays above 0). The output settles at
# R x 1 A = 5 V. Values: 12 V in, L = 1 mH, C = 47 uF, a 5 ohm load; the
# transistor and the diode have on-resistances Rs, Rd, the inductor a winding
# resistance RL. Switching at ~5.8 kHz (on ~71 us: dI L/(Vin - v); off ~100 us:
# dI L/v).
#
# Bond graph: Vin -> [transistor: switched 1-junction, Rs] -> 0-junction n_sw
# (the switch node) <- [diode: switched 1-junction with one more bond, to Rd;
# on, it ties n_sw to ground through Rd; off, it carries no current] ->
# 1-junction of the inductor (L, RL, current sensor iL) -> 0-junction of the
# output (C, load R, voltage sensor v).
#
# Expected state equations (co-energy states f_L = iL, e_C = v):
#   on  (transistor on, diode off):
#       L diL/dt = Vin - (Rs + RL) iL - v
#       C dv/dt  = iL - v/R
#   off (transistor off, diode on):
#       L diL/dt = -(Rd + RL) iL - v
#       C dv/dt  = iL - v/R
#   y: iL, v (C = I, D = 0); Vin reaches only the on mode (B = 0 when off).
# Transfer functions: on  v/Vin = R / den_on, iL/Vin = (R C s + 1) / den_on,
#   den_on = L C R s^2 + (L + (Rs + RL) R C) s + R + Rs + RL;  off: 0 (no input).
# Natural frequency 1/sqrt(L C) = 4.6e3 rad/s (0.73 kHz), below the switching
# frequency: the output is an LC filter of the switch-node voltage.
#
# What it exercises: a fast switching system (a switch every ~85 us, at a
# sample rate of MHz) where every time constant of the diagnosis must
# come from the system, not from a seconds-scale default; a mode without input.
format: hybond/1
name: buck_converter
description: "hysteretic current-mode DC-DC buck converter, 12 V in, 1 A into 5 ohm"

parameters:
  Vin: {value: 12,      unit: V,   description: input voltage}
  L:   {value: 1.0e-3,  unit: H,   description: inductance}
  RL:  {value: 0.05,    unit: ohm, description: inductor winding resistance}
  C:   {value: 47e-6,   unit: F,   description: output capacitance}
  R:   {value: 5,       unit: ohm, description: load (1 A at 5 V)}
  Rs:  {value: 0.03,    unit: ohm, description: transistor on-resistance}
  Rd:  {value: 0.05,    unit: ohm, description: diode on-resistance}

elements:
  Vs:    {type: Se, value: Vin}          # input: supply voltage
  sw:    {type: "1", switch: true}       # transistor
  Rs:    {type: R, value: Rs}
  n_sw:  {type: "0"}                     # switch node
  diode: {type: "1", switch: true}       # freewheeling diode
  Rd:    {type: R, value: Rd}
  j_L:   {type: "1"}                     # inductor current iL
  L:     {type: I, value: L}
  RL:    {type: R, value: RL}
  n_out: {type: "0"}                     # output voltage v
  C:     {type: C, value: C}
  load:  {type: R, value: R}
  iL:    {type: Df}                      # y1: inductor current
  v:     {type: De}                      # y2: output voltage

bonds:
  - Vs -> sw
  - sw -> Rs
  - sw -> n_sw
  - n_sw -> diode
  - diode -> Rd
  - n_sw -> j_L
  - j_L -> L
  - j_L -> RL
  - j_L -> n_out
  - n_out -> C
  - n_out -> load
  - j_L -> iL
  - n_out -> v

modes:
  on:  {off: [diode], description: "transistor on, diode blocking"}
  off: {off: [sw], description: "transistor off, diode freewheeling"}

automaton:
  initial: on
  transitions:
    - {from: on,  to: off, when: "iL >= 1.25"}
    - {from: off, to: on,  when: "iL <= 0.75"}
