# Two tanks: bias of 5 mm (5 noise sigmas) on the level sensor of T2 from
# t = 60 s, while the valve is closed and T2 is decoupled from T1 and the pump.
format: hybond-scenario/1
name: two_tanks_bias_h2
description: "Two tanks: 5 mm bias on the T2 level sensor from t = 60 s"
model: ../two_tanks_valve.yaml
t_end: 120         # s
dt: 0.1            # s
mode0: closed
x0: {e_T1: 0.35, e_T2: 0.0}            # m
noise: {h1: 0.001, h2: 0.001}          # m (1 mm)
seed: 12
faults:
  - {kind: bias, output: h2, start: 60.0, offset: 0.005}   # m, 5 sigma
