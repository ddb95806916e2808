# Drivetrain: the clutch fails to engage from t = 2.0 s (worn shoes or a
# broken spring: a discrete fault, the switched junction held off). The
# second engagement, commanded near t = 2.4 s, does not happen; the motor runs
# on alone towards 470 rad/s.
format: hybond-scenario/1
name: drivetrain_clutch_stuck_open
description: "Drivetrain: clutch stuck open from t = 2.0 s"
model: ../drivetrain_clutch.yaml
t_end: 4.0         # s
dt: 5.0e-4         # s
mode0: open
inputs:
  V: {steps: [[0, 24], [1.2, 6], [2.0, 24], [3.2, 6]]}   # V: run, idle, run, idle
noise: {i: 0.1, w1: 0.5, w2: 0.5}      # A, rad/s, rad/s
seed: 23
faults:
  - {kind: stuck, switch: clutch, start: 2.0, state: off}
