# A valve-controlled single-acting hydraulic cylinder: supply pressure Ps
# through a spool-valve orifice (opening xv, a signal) into a chamber of oil
# compliance V/beta, a leakage orifice back to the tank, a piston of area Ap
# (TF: force = Ap p, flow = Ap v) moving a mass against a spring and a damper.
#
# Reference system: the valve-controlled cylinder of Merritt, "Hydraulic
# Control Systems", Wiley 1967, ch. 3 and 5 (one chamber).
# Expected state equations (co-energy states p, v, F = k x):
#   V/beta p' = Cd xv sign(Ps - p) sqrt|Ps - p| - Cl sign(p) sqrt|p| - Ap v
#   m v' = Ap p - F - b v,   F' = k v
#
# Orifice laws (Merritt, Hydraulic Control Systems, 1967, ch. 3) with the
# density folded into Cd, Cl (SI units). Nonlinear: the laws are R laws and
# the valve law reads the signal xv.
format: hybond/1
name: hydraulic_servo
description: valve-controlled hydraulic cylinder with orifice laws
parameters:
  Ps: {value: 1.0e7, unit: Pa, description: supply pressure}
  Cd: {value: 2.0e-6, unit: m^3/(s Pa^0.5 m), description: valve orifice coefficient per unit opening}
  Cl: {value: 1.0e-9, unit: m^3/(s Pa^0.5), description: leakage orifice coefficient}
  V: {value: 1.0e-4, unit: m^3, description: chamber volume}
  beta: {value: 1.4e9, unit: Pa, description: bulk modulus of the oil}
  Ap: {value: 2.0e-3, unit: m^2, description: piston area}
  m: {value: 20, unit: kg}
  k: {value: 2.0e5, unit: N/m}
  b: {value: 2.0e3, unit: N s/m}
  Cv: V/beta
signals:
  xv: {unit: m, description: spool opening}
elements:
  S: {type: Se, value: Ps, description: supply}
  jv: {type: "1"}
  valve: {type: R, law: "f = Cd*xv*sign(e)*sqrt(abs(e))"}
  ch: {type: "0"}
  oil: {type: C, value: Cv, description: chamber compliance}
  leak: {type: R, law: "f = Cl*sign(e)*sqrt(abs(e))"}
  p: {type: De, unit: Pa}
  piston: {type: TF, value: 1/Ap}
  jm: {type: "1"}
  mass: {type: I, value: m}
  spring: {type: C, value: 1/k}
  damper: {type: R, value: b}
  v: {type: Df, unit: m/s}
bonds:
  - S -> jv
  - jv -> valve
  - jv -> ch
  - ch -> oil
  - ch -> leak
  - ch -> p
  - ch -> piston
  - piston -> jm
  - jm -> mass
  - jm -> spring
  - jm -> damper
  - jm -> v
