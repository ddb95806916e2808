# Drivetrain with a centrifugal clutch (models/drivetrain_clutch.yaml),
# fault-free: the supply steps between 24 V (the clutch engages near 350 rad/s)
# and 6 V (it opens below 250 rad/s), four clutch switches in 4 s. Noise: 0.1 A
# on the current (a 50 A Hall sensor, 0.2 %), 0.5 rad/s on both encoders;
# sampled at 2 kHz.
format: hybond-scenario/1
name: drivetrain_noise
description: "Drivetrain with a centrifugal clutch, fault-free, sensor noise"
model: ../drivetrain_clutch.yaml
t_end: 4.0         # s
dt: 5.0e-4         # s (2 kHz)
mode0: open
inputs:
  V: {steps: [[0, 24], [1.2, 6], [2.0, 24], [3.2, 6]]}   # V: run, idle, run, idle
noise: {i: 0.1, w1: 0.5, w2: 0.5}      # A, rad/s, rad/s
seed: 21
