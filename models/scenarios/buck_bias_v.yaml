# Buck converter: bias of 25 mV (5 noise sigmas) on the output-voltage sensor
# from t = 2.5 ms.
format: hybond-scenario/1
name: buck_bias_v
description: "Buck converter: 25 mV bias on the output-voltage sensor from t = 2.5 ms"
model: ../buck_converter.yaml
t_end: 5.0e-3      # s
dt: 5.0e-7         # s
mode0: on
x0: {f_L: 0.75, e_C: 5.0}              # A, V
noise: {iL: 0.01, v: 0.005}            # A, V
seed: 32
faults:
  - {kind: bias, output: v, start: 2.5e-3, offset: 0.025}  # V, 5 sigma
