# Sim3Tanks fault f8: the closed outlet valve K1 of tank 1 leaks from t = 30 s
# (opening f = 0.2: K1 = f for a closed valve) -- the valve's switched junction
# stuck on, its opening a parameter.
format: hybond-scenario/1
name: sim3tanks_leak_K1
description: "Sim3Tanks: valve K1 leaks (f = 0.2) from t = 30 s (fault f8)"
model: ../../sim3tanks.yaml
t_end: 60          # s
dt: 0.5            # s
x0: {e_T1: 25.0, e_T2: 25.0, e_T3: 20.0}   # cm
parameters: {K1: 0.2}
inputs: {u1: 0.9334813, u2: 0.9334813}
faults:
  - {kind: stuck, switch: v1, start: 30.0, state: "on"}
