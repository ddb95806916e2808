# Issue 11's evaluation of the drivetrain with a centrifugal clutch: every plant parameter drawn within
# +-5 % while the observers keep the nominal model, the scenario's sensor noise
# (models/scenarios/drivetrain_noise.yaml), every fault class; sensor and actuator fault sizes
# and component changes in multiples of the minimal detectable size hybond's robust method
# reports.
# hybond's robust method and the paper's rules (learnt thresholds) on the same runs.
# Run it:  hybond campaign models/campaigns/drivetrain_clutch_robust.yaml --workers 2 --out campaign-drivetrain_clutch-robust
format: hybond-campaign/1
name: drivetrain_clutch_robust
description: "Drivetrain with a centrifugal clutch, parameters within 5 %, scenario noise: robust method vs the paper's rules"
model: ../drivetrain_clutch.yaml
runs: 1000
seed: 121
t_end: 4.0               # s
dt: 5.0e-4               # s (2 kHz)
mode0: open
inputs:
  - {V: {steps: [[0, 24], [1.2, 6], [2.0, 24], [3.2, 6]]}}   # run, idle, run, idle
  - {V: {steps: [[0, 24], [2.0, 6]]}}
noise:
  - {i: 0.1, w1: 0.5, w2: 0.5}                # models/scenarios/drivetrain_noise.yaml
mismatch:
  tolerances: {"*": 0.05}                     # every base parameter within +-5 %
  levels: [1]
faults:
  fault_free: 0.2
  onset: {uniform: ["0.1*t_end", "0.8*t_end"]}
  classes:
    - {kind: bias, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: drift, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: gain, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: stuck, output: "*"}
    - {kind: bias, input: V, magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: component, parameter: [Ra, b1, b2], magnitude: {range: [0.5, 4], relative_to: detectable}, sign: positive}
    - {kind: stuck, switch: clutch, state: [on, off], onset: {near_switch: 0.1}}
diagnosers:
  - {name: robust, method: robust, options: {tolerance: 0.05}}   # the bound covers the drawn plants
  - {name: paper-learnt, method: paper, learn: {factor: 1.5, rule: max}}
metrics:
  magnitude_bins: 4                         # no ROC reruns: issue 11's figures need none
