# Sim3Tanks fault f11 (offset of the level sensor of tank 1) at its default
# operating point h1 = h2 = 25 cm, h3 = 20 cm (pumps at u = (Beta/Qmax) sqrt(5)).
format: hybond-scenario/1
name: sim3tanks_h1_offset
description: "Sim3Tanks: +2 cm offset on the h1 sensor from t = 30 s (fault f11)"
model: ../../sim3tanks.yaml
t_end: 60          # s
dt: 0.5            # s
x0: {e_T1: 25.0, e_T2: 25.0, e_T3: 20.0}   # cm
inputs: {u1: 0.9334813, u2: 0.9334813}
noise: {h1: 0.05, h2: 0.05, h3: 0.05}      # cm
seed: 11
faults:
  - {kind: bias, output: h1, start: 30.0, offset: 2.0}
