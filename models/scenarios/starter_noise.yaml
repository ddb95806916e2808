# DC motor with a two-step starting resistor (models/dc_motor_starter.yaml),
# fault-free: a start from rest (start1 -> start2 -> run), a stop (the supply
# set to 0 V at t = 4 s: back to start1 below 20 rad/s) and a second start at
# t = 5.5 s; five switches in 9 s. Noise: 0.05 A on the current, 0.2 rad/s on
# the speed, 20 mV on both voltages; sampled at 1 kHz.
format: hybond-scenario/1
name: starter_noise
description: "DC motor starter, fault-free, sensor noise"
model: ../dc_motor_starter.yaml
t_end: 9.0         # s
dt: 1.0e-3         # s
mode0: start1
inputs:
  U: {steps: [[0, 24], [4.0, 0], [5.5, 24]]}   # V: start, stop, start again
noise: {i: 0.05, w: 0.2, vs: 0.02, vt: 0.02}     # A, rad/s, V, V
seed: 41
