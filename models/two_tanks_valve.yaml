# Two tanks joined by an on/off valve, with a level sensor on each tank.
#
# Reference system: tanks T1 and T3 of the three-tank benchmark Sim3Tanks
# (Farias, Queiroz, Bessa, Medeiros, Cordeiro & Palhares, "Sim3Tanks: a
# benchmark model simulator for process control and monitoring", IEEE Access 6,
# 62234-62254, 2018, doi:10.1109/ACCESS.2018.2874752; its default physical
# parameters and flow equations): tank radius 5 cm, height 50 cm, pipe radius
# 0.6 cm, orifice flow Q = K Beta sqrt(dh) with Beta = mu pi r_p^2 sqrt(2 g)
# = 5.01e-4 m^2.5/s (mu = 1), pump flow up to 120 cm^3/s.
# Here the orifices are linearised (R = dh/dQ = 2 sqrt(dh0)/(K Beta) at an
# operating head dh0; the valve openings K < 1 are ours) and, as in the
# paper's tank, the level h (m) is the effort and the volume flow (m^3/s) the
# flow, so a tank is a C of value A (its base area) and an orifice an R in s/m^2.
#
# A pump feeds T1 (flow source Q1); T1 drains through its own outlet R1; the
# switched valve (a switched 1-junction carrying R13) joins T1 to T2; T2 drains
# through R2. Level sensors h1, h2 (De on the tanks' 0-junctions).
# Automaton (a level controller): open the valve when h1 >= 0.40 m, close it
# when h1 <= 0.30 m.
#
# Expected state equations (co-energy states e_T1 = h1, e_T2 = h2):
#   closed: A1 dh1/dt = Q1 - h1/R1,                      A2 dh2/dt = -h2/R2
#   open:   A1 dh1/dt = Q1 - h1/R1 - (h1 - h2)/R13,      A2 dh2/dt = (h1 - h2)/R13 - h2/R2
#   y: h1, h2 (C = I, D = 0 in both modes)
# Transfer functions h/Q1: closed  h1 = R1/(A1 R1 s + 1), h2 = 0 (decoupled);
#   open  h1 = R1 (A2 R2 R13 s + R2 + R13) / den,  h2 = R1 R2 / den,
#   den = A1 A2 R1 R2 R13 s^2 + (A1 R1 (R2 + R13) + A2 R2 (R1 + R13)) s + R1 + R2 + R13.
# Equilibria at Q1 = 60 cm^3/s: closed h1 -> Q1 R1 = 0.60 m (crosses 0.40);
# open h1 -> 0.14 m (crosses 0.30): the valve cycles (period ~37 s, open ~5 s of it).
#
# What it exercises: decoupling. With the valve closed, h1 sees only T1 and h2
# only T2: (A_closed, c_h1) and (A_closed, c_h2) are not observable, and T2 has
# no input; each observer must run on the part of the state its output sees.
format: hybond/1
name: two_tanks_valve
description: two tanks joined by an on/off valve, level sensors (after Sim3Tanks)

parameters:
  A1:  {value: 7.854e-3, unit: m^2,    description: base area of T1 (radius 5 cm)}
  A2:  {value: 7.854e-3, unit: m^2,    description: base area of T2 (radius 5 cm)}
  R1:  {value: 1.0e4,    unit: s/m^2,  description: "T1 outlet, linearised (K = 0.24 at dh0 = 0.35 m)"}
  R13: {value: 1.5e3,    unit: s/m^2,  description: "connecting valve, linearised (K = 0.84 at dh0 = 0.1 m)"}
  R2:  {value: 1.5e3,    unit: s/m^2,  description: "T2 outlet, linearised (K = 0.60 at dh0 = 0.05 m)"}
  Qp:  {value: 6.0e-5,   unit: m^3/s,  description: "pump flow (60 cm^3/s, half the Sim3Tanks maximum)"}

elements:
  Q1:    {type: Sf, value: Qp}           # input: pump flow into T1
  t1:    {type: "0"}                     # common level h1
  T1:    {type: C, value: A1}
  out1:  {type: R, value: R1}
  valve: {type: "1", switch: true}       # on/off connecting valve
  R13:   {type: R, value: R13}
  t2:    {type: "0"}                     # common level h2
  T2:    {type: C, value: A2}
  out2:  {type: R, value: R2}
  h1:    {type: De}                      # y1: level of T1
  h2:    {type: De}                      # y2: level of T2

bonds:
  - Q1 -> t1
  - t1 -> T1
  - t1 -> out1
  - t1 -> valve
  - valve -> R13
  - valve -> t2
  - t2 -> T2
  - t2 -> out2
  - t1 -> h1
  - t2 -> h2

modes:
  closed: {off: [valve], description: "valve closed, tanks decoupled"}
  open:   {description: valve open}

automaton:
  initial: closed
  transitions:
    - {from: closed, to: open,   when: "h1 >= 0.40"}
    - {from: open,   to: closed, when: "h1 <= 0.30"}
