# Drivetrain: bias of 2.5 rad/s (5 noise sigmas) on the load-speed sensor w2
# from t = 2.8 s, while the clutch is engaged (w2 = w1 in the model: the
# fault must be told apart from the motor-speed sensor).
format: hybond-scenario/1
name: drivetrain_bias_w2
description: "Drivetrain: 2.5 rad/s bias on the load-speed sensor from t = 2.8 s"
model: ../drivetrain_clutch.yaml
t_end: 4.0         # s
dt: 5.0e-4         # s
mode0: open
inputs:
  V: {steps: [[0, 24], [1.2, 6], [2.0, 24], [3.2, 6]]}   # V: run, idle, run, idle
noise: {i: 0.1, w1: 0.5, w2: 0.5}      # A, rad/s, rad/s
seed: 22
faults:
  - {kind: bias, output: w2, start: 2.8, offset: 2.5}      # rad/s, 5 sigma
