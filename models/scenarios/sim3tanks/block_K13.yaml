# Sim3Tanks fault f6 of full size: pipe 13 blocked (K13 = 1 - f, f = 1) from
# t = 45 s -- the valve's switched junction stuck off. Tank 1 then rises (to
# about 46 cm by the end, below the tank height Hmax = 50 cm).
format: hybond-scenario/1
name: sim3tanks_block_K13
description: "Sim3Tanks: pipe 13 blocked from t = 45 s (fault f6, f = 1)"
model: ../../sim3tanks.yaml
t_end: 60          # s
dt: 0.5            # s
x0: {e_T1: 25.0, e_T2: 25.0, e_T3: 20.0}   # cm
inputs: {u1: 0.9334813, u2: 0.9334813}
faults:
  - {kind: stuck, switch: v13, start: 45.0, state: "off"}
