# Two tanks with a switched valve (models/two_tanks_valve.yaml), fault-free,
# with level-sensor noise of 1 mm (a pressure or ultrasonic level sensor on a
# 50 cm lab tank), sampled at 10 Hz. The valve cycles every ~37 s.
format: hybond-scenario/1
name: two_tanks_noise
description: "Two tanks with a switched valve, fault-free, 1 mm level noise"
model: ../two_tanks_valve.yaml
t_end: 120         # s: three valve cycles
dt: 0.1            # s
mode0: closed
x0: {e_T1: 0.35, e_T2: 0.0}            # m
noise: {h1: 0.001, h2: 0.001}          # m (1 mm)
seed: 11
