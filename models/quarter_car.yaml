# Quarter-car suspension: sprung (body) mass ms on a spring ks and damper bs,
# unsprung (wheel) mass mu on the tyre stiffness kt, driven by the road
# vertical velocity. Motion about static equilibrium (gravity cancels).
#
# Reference system: the standard two-degree-of-freedom quarter-car model
# (Gillespie, "Fundamentals of Vehicle Dynamics", SAE 1992, ch. 6; Karnopp,
# Margolis & Rosenberg, "System Dynamics", ch. 4), positions zs, zu, road zr:
#   ms zs'' = ks (zu - zs) + bs (zu' - zs')
#   mu zu'' = kt (zr - zu) - ks (zu - zs) - bs (zu' - zs')
# Typical passenger-car values (per wheel): ms = 250 kg, mu = 35 kg,
# ks = 16 kN/m, bs = 1 kN s/m, kt = 160 kN/m.
# Bond graph: the road velocity is a flow source; a 0-junction carries the tyre
# force (tyre deflection rate vr - vu), 1-junctions the wheel and body
# velocities, a 0-junction the suspension force and a 1-junction the
# suspension deflection rate vu - vs shared by ks and bs. C elements take
# compliances 1/k.
#
# Expected state equations (q_kt = zr - zu, p_mu = mu vu, q_ks = zu - zs, p_ms = ms vs):
#   d q_kt/dt = vr - p_mu/mu
#   d p_mu/dt = kt q_kt - ks q_ks - bs (p_mu/mu - p_ms/ms)
#   d q_ks/dt = p_mu/mu - p_ms/ms
#   d p_ms/dt = ks q_ks + bs (p_mu/mu - p_ms/ms)
#   y:  vs = p_ms/ms,  Ft = kt q_kt,  Fs = ks q_ks + bs (p_mu/mu - p_ms/ms)
# Body-mode natural frequency about sqrt(ks kt/(ks + kt)/ms) = 7.6 rad/s (1.2 Hz),
# wheel hop about sqrt((ks + kt)/mu) = 71 rad/s (11 Hz).
format: hybond/1
name: quarter_car
description: quarter-car suspension driven by the road velocity

parameters:
  ms: {value: 250,    unit: kg,    description: sprung (body) mass}
  mu: {value: 35,     unit: kg,    description: unsprung (wheel) mass}
  ks: {value: 16000,  unit: N/m,   description: suspension spring stiffness}
  bs: {value: 1000,   unit: N s/m, description: suspension damping}
  kt: {value: 160000, unit: N/m,   description: tyre stiffness}

elements:
  vr:    {type: Sf}               # input u: road vertical velocity (nominal 0)
  tyre:  {type: "0"}              # tyre force
  kt:    {type: C, value: 1/kt}
  wheel: {type: "1"}              # wheel velocity vu
  mu:    {type: I, value: mu}
  susp:  {type: "0"}              # suspension force
  defl:  {type: "1"}              # suspension deflection rate vu - vs
  ks:    {type: C, value: 1/ks}
  bs:    {type: R, value: bs}
  body:  {type: "1"}              # body velocity vs
  ms:    {type: I, value: ms}
  vs:    {type: Df}               # output: body velocity
  Ft:    {type: De}               # output: tyre force
  Fs:    {type: De}               # output: suspension force

bonds:
  - vr -> tyre
  - tyre -> kt
  - tyre -> wheel
  - wheel -> mu
  - wheel -> susp
  - susp -> defl
  - defl -> ks
  - defl -> bs
  - susp -> body
  - body -> ms
  - body -> vs
  - tyre -> Ft
  - susp -> Fs
