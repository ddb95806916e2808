# DC motor starter: bias of 0.1 V (5 noise sigmas) on the motor-terminal
# voltage sensor vt from t = 3.0 s (in run mode, where vt and vs are the same
# signal in the model).
format: hybond-scenario/1
name: starter_bias_vt
description: "DC motor starter: 0.1 V bias on the motor-terminal voltage from t = 3 s"
model: ../dc_motor_starter.yaml
t_end: 9.0         # s
dt: 1.0e-3         # s
mode0: start1
inputs:
  U: {steps: [[0, 24], [4.0, 0], [5.5, 24]]}   # V: start, stop, start again
noise: {i: 0.05, w: 0.2, vs: 0.02, vt: 0.02}     # A, rad/s, V, V
seed: 42
faults:
  - {kind: bias, output: vt, start: 3.0, offset: 0.1}      # V, 5 sigma
