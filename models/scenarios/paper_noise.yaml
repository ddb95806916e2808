# Fault-free run with gaussian measurement noise on every sensor
format: hybond-scenario/1
name: paper_noise
description: "Fault-free run with gaussian measurement noise on every sensor"
model: ../dc_motor_pump_tank.yaml
t_end: 10          # s, as in the paper's Figures 12-17
dt: 1.0e-3         # s
mode0: closed      # valve closed, system at rest (x0 = 0)
noise: {i: 0.05, omega: 0.5, l: 0.005}                   # standard deviations, output units
seed: 2021
