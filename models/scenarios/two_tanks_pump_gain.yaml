# Two tanks: the pump delivers 80 % of its commanded flow from t = 60 s (a
# worn pump or a partly blocked suction: an actuator gain fault). T1 then
# fills more slowly (closed-mode equilibrium 0.48 m instead of 0.60 m).
format: hybond-scenario/1
name: two_tanks_pump_gain
description: "Two tanks: pump at 80 % of its commanded flow from t = 60 s"
model: ../two_tanks_valve.yaml
t_end: 120         # s
dt: 0.1            # s
mode0: closed
x0: {e_T1: 0.35, e_T2: 0.0}            # m
noise: {h1: 0.001, h2: 0.001}          # m (1 mm)
seed: 13
faults:
  - {kind: gain, input: Q1, start: 60.0, factor: 0.8}
