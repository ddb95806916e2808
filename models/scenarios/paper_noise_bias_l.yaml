# The paper's system with the noise of paper_noise.yaml and a bias of 5 noise
# sigmas (0.025 m) on the level sensor from t = 5 s; thresholds learnt, default
# poles (no diagnosis: keys), as the acceptance test of issue 9 runs it.
format: hybond-scenario/1
name: paper_noise_bias_l
description: "The paper's system, sensor noise, 0.025 m bias on the level sensor from t = 5 s"
model: ../dc_motor_pump_tank.yaml
t_end: 10          # s
dt: 1.0e-3         # s
mode0: closed      # valve closed, system at rest (x0 = 0)
noise: {i: 0.05, omega: 0.5, l: 0.005}                   # as paper_noise.yaml
seed: 2022
faults:
  - {kind: bias, output: l, start: 5.0, offset: 0.025}   # m, 5 sigma
