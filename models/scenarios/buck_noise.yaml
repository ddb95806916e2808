# Hysteretic buck converter (models/buck_converter.yaml), fault-free, in
# steady state (iL = 1 A, v = 5 V at t = 0), switching at ~5.9 kHz. Sampled at
# 2 MHz (a fast ADC of a digitally controlled converter); noise 10 mA on the
# current (a shunt amplifier, 1 % of the mean current) and 5 mV on the output
# voltage (0.1 %).
format: hybond-scenario/1
name: buck_noise
description: "Hysteretic buck converter, fault-free, sensor noise"
model: ../buck_converter.yaml
t_end: 5.0e-3      # s: ~30 switching periods
dt: 5.0e-7         # s (2 MHz)
mode0: on
x0: {f_L: 0.75, e_C: 5.0}              # A, V: the bottom of the ripple
noise: {iL: 0.01, v: 0.005}            # A, V
seed: 31
