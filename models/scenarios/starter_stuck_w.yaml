# DC motor starter: the speed sensor freezes at its reading of t = 6.0 s
# (a stalled encoder interface), during the second start.
format: hybond-scenario/1
name: starter_stuck_w
description: "DC motor starter: speed sensor frozen from t = 6 s"
model: ../dc_motor_starter.yaml
t_end: 9.0         # s
dt: 1.0e-3         # s
mode0: start1
inputs:
  U: {steps: [[0, 24], [4.0, 0], [5.5, 24]]}   # V: start, stop, start again
noise: {i: 0.05, w: 0.2, vs: 0.02, vt: 0.02}     # A, rad/s, V, V
seed: 43
faults:
  - {kind: stuck, output: w, start: 6.0}
