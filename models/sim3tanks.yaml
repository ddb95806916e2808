# Sim3Tanks: the three-tank benchmark of e-controls/Sim3Tanks (MIT licence),
# written from its published equations (src/sysDynamicModel.m,
# src/sysFlowRates.m) and default parameters (src/defaultPhysicalParam.m,
# src/defaultOperationMode.m); units cm, s, cm^3/s.
#
# Reference system: Sim3Tanks, https://github.com/e-controls/Sim3Tanks (MIT).
# Expected state equations (co-energy states: the levels h1, h2, h3):
#   Sc h1' = Q1in - Qa - Q13 - Q1
#   Sc h2' = Q2in - Qb - Q23 - Q2
#   Sc h3' = Q3in + Q13 + Q23 + Qa + Qb - Q3
#   Q13 = K13 Beta sign(h1 - h3) sqrt|h1 - h3|   (Q23 alike)
#   Qa  = Ka Beta sign(dh) sqrt|dh|, dh = max(h1, h0) - max(h3, h0)
#         (the transmission pipe at height h0: its 8 flow regimes; Qb alike)
#   Qi  = Ki Beta sqrt|hi|,  Qiin = Kpi sat(Qmax ui, [Qmin, Qmax])
#   Beta = mu S sqrt(2 g), S = pi Rpipe^2, Sc = pi Rtank^2
#
# Bond graph: a tank is a C (q = Sc h, so its effort is the level h) on a
# 0-junction; each pipe is an R with an orifice law on a switched 1-junction:
# the valve, off when closed. A valve's opening K in [0, 1] (1 - f for a
# clogging fault of size f, f for a leaking closed valve) is a parameter,
# overridden per mode or per scenario. The pumps are flow sources driven by
# normalised commands u1, u2, u3 in [0, 1]; the pump valves Kp1..Kp3 are
# parameters (a switched junction in series with a flow source would short it).
# Not modelled: the level saturation [0, Hmax] that Sim3Tanks applies after
# each step (the runs here stay inside the tanks).
#
# Default mode (defaultOperationMode.m): Kp1, Kp2, K13, K23, K3 open; Kp3, Ka,
# Kb, K1, K2 closed. Its linear model at h1 = h2 = x1op, h3 = 0.8 x1op is
# Sim3Tanks' getDefaultLinearModel (tests/test_sim3tanks.py).
format: hybond/1
name: sim3tanks
description: three-tank system of Sim3Tanks (e-controls, MIT), nonlinear, 10 valves
parameters:
  Rtank: {value: 5, unit: cm, description: radius of the tanks}
  Hmax: {value: 50, unit: cm, description: height of the tanks}
  Rpipe: {value: 0.6, unit: cm, description: radius of the pipes}
  h0: {value: 30, unit: cm, description: height of the transmission pipes a and b}
  mu: {value: 1, description: flow correction term}
  g: {value: 981, unit: cm/s^2}
  Qmin: {value: 0, unit: cm^3/s, description: minimum pump flow}
  Qmax: {value: 120, unit: cm^3/s, description: maximum pump flow}
  Sc: {value: pi*Rtank**2, unit: cm^2, description: cross-section of a tank}
  S: {value: pi*Rpipe**2, unit: cm^2, description: cross-section of a pipe}
  Beta: {value: mu*S*sqrt(2*g), unit: cm^2.5/s}
  Kp1: 1
  Kp2: 1
  Kp3: 0
  Ka: 1
  Kb: 1
  K13: 1
  K23: 1
  K1: 1
  K2: 1
  K3: 1
signals:
  u1: {description: "pump 1 command, 0..1"}
  u2: {description: "pump 2 command, 0..1"}
  u3: {description: "pump 3 command, 0..1"}
elements:
  P1: {type: MSf, value: "Kp1*min(max(Qmax*u1, Qmin), Qmax)", description: pump 1}
  P2: {type: MSf, value: "Kp2*min(max(Qmax*u2, Qmin), Qmax)", description: pump 2}
  P3: {type: MSf, value: "Kp3*min(max(Qmax*u3, Qmin), Qmax)", description: pump 3}
  J1: {type: "0"}
  J2: {type: "0"}
  J3: {type: "0"}
  T1: {type: C, value: Sc, description: tank 1}
  T2: {type: C, value: Sc, description: tank 2}
  T3: {type: C, value: Sc, description: tank 3}
  h1: {type: De, unit: cm}
  h2: {type: De, unit: cm}
  h3: {type: De, unit: cm}
  v13: {type: "1", switch: true, description: valve K13}
  R13: {type: R, law: "f = K13*Beta*sign(e)*sqrt(abs(e))"}
  Q13: {type: Df, unit: cm^3/s}
  v23: {type: "1", switch: true, description: valve K23}
  R23: {type: R, law: "f = K23*Beta*sign(e)*sqrt(abs(e))"}
  Q23: {type: Df, unit: cm^3/s}
  v3: {type: "1", switch: true, description: valve K3 (outlet of tank 3)}
  R3: {type: R, law: "f = K3*Beta*sqrt(abs(e))"}
  Q3: {type: Df, unit: cm^3/s}
  va: {type: "1", switch: true, description: valve Ka (pipe a at h0)}
  Ra: {type: R, law: "f = Ka*Beta*sign(max(h1, h0) - max(h3, h0))*sqrt(abs(max(h1, h0) - max(h3, h0)))"}
  Qa: {type: Df, unit: cm^3/s}
  vb: {type: "1", switch: true, description: valve Kb (pipe b at h0)}
  Rb: {type: R, law: "f = Kb*Beta*sign(max(h2, h0) - max(h3, h0))*sqrt(abs(max(h2, h0) - max(h3, h0)))"}
  Qb: {type: Df, unit: cm^3/s}
  v1: {type: "1", switch: true, description: valve K1 (outlet of tank 1)}
  R1: {type: R, law: "f = K1*Beta*sqrt(abs(e))"}
  Q1: {type: Df, unit: cm^3/s}
  v2: {type: "1", switch: true, description: valve K2 (outlet of tank 2)}
  R2: {type: R, law: "f = K2*Beta*sqrt(abs(e))"}
  Q2: {type: Df, unit: cm^3/s}
bonds:
  - P1 -> J1
  - P2 -> J2
  - P3 -> J3
  - J1 -> T1
  - J2 -> T2
  - J3 -> T3
  - J1 -> h1
  - J2 -> h2
  - J3 -> h3
  - J1 -> v13
  - v13 -> J3
  - v13 -> R13
  - v13 -> Q13
  - J2 -> v23
  - v23 -> J3
  - v23 -> R23
  - v23 -> Q23
  - J3 -> v3
  - v3 -> R3
  - v3 -> Q3
  - J1 -> va
  - va -> J3
  - va -> Ra
  - va -> Qa
  - J2 -> vb
  - vb -> J3
  - vb -> Rb
  - vb -> Qb
  - J1 -> v1
  - v1 -> R1
  - v1 -> Q1
  - J2 -> v2
  - v2 -> R2
  - v2 -> Q2
modes:
  default: {off: [va, vb, v1, v2], description: "defaultOperationMode: Ka, Kb, K1, K2 closed"}
  pipes_ab: {off: [v1, v2], description: "transmission pipes a, b open as well"}
  leak_T1: {off: [va, vb, v2], parameters: {K1: 0.2},
            description: "fault f8: valve K1 leaks (closed valve open by f = 0.2)"}
  clog_13: {off: [va, vb, v1, v2], parameters: {K13: 0.5},
            description: "fault f6: pipe 13 clogged (K13 = 1 - f, f = 0.5)"}
