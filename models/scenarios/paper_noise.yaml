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
diagnosis:                 # read by the diagnosis package (hybond diagnose)
  poles: ["-70+1j", "-70-1j", -70]              # Eq. (23), every observer
  # no thresholds: sigma_i = 0.05 A is above T11 = 0.03 of Table 4, which
  # would raise alarms on noise alone; hybond diagnose learns them instead
  # from a fault-free run with the same noise (another seed)
  learn: {factor: 1.5, rule: max}
