# Buck converter: the supply sags by 2 V (12 V -> 10 V) from t = 2.5 ms (an
# actuator bias). The current loop keeps the 0.75-1.25 A band, so the on
# times lengthen (71 us -> 100 us).
format: hybond-scenario/1
name: buck_supply_sag
description: "Buck converter: supply 2 V low from t = 2.5 ms"
model: ../buck_converter.yaml
t_end: 5.0e-3      # s
dt: 5.0e-7         # s
mode0: on
x0: {f_L: 0.75, e_C: 5.0}              # A, V
noise: {iL: 0.01, v: 0.005}            # A, V
seed: 33
faults:
  - {kind: bias, input: Vs, start: 2.5e-3, offset: -2.0}   # V
