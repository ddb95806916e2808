# Issue 11's evaluation of the dc motor starter (3 modes, 4 outputs): every plant parameter drawn within
# +-5 % while the observers keep the nominal model, the scenario's sensor noise
# (models/scenarios/starter_noise.yaml), every fault class; sensor and actuator fault sizes
# and component changes in multiples of the minimal detectable size hybond's robust method
# reports.
# hybond's robust method and the paper's rules (learnt thresholds) on the same runs.
# Run it:  hybond campaign models/campaigns/dc_motor_starter_robust.yaml --workers 2 --out campaign-dc_motor_starter-robust
format: hybond-campaign/1
name: dc_motor_starter_robust
description: "DC motor starter (3 modes, 4 outputs), parameters within 5 %, scenario noise: robust method vs the paper's rules"
model: ../dc_motor_starter.yaml
runs: 1000
seed: 141
t_end: 9.0               # s
dt: 1.0e-3               # s
mode0: start1
inputs:
  - {U: {steps: [[0, 24], [4.0, 0], [5.5, 24]]}}   # start, stop, start again
  - {U: 24}
noise:
  - {i: 0.05, w: 0.2, vs: 0.02, vt: 0.02}     # models/scenarios/starter_noise.yaml
mismatch:
  tolerances: {"*": 0.05}                     # every base parameter within +-5 %
  levels: [1]
faults:
  fault_free: 0.2
  onset: {uniform: [0.5, "0.8*t_end"]}
  classes:
    - {kind: bias, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: drift, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: gain, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: stuck, output: "*"}
    - {kind: bias, input: U, magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: component, parameter: [R1, R2, Ra, b], magnitude: {range: [0.5, 4], relative_to: detectable}, sign: positive}
    - {kind: stuck, switch: [byp1, byp2], state: [on, off], onset: {near_switch: 0.2}}
diagnosers:
  - {name: robust, method: robust, options: {tolerance: 0.05}}   # the bound covers the drawn plants
  - {name: paper-learnt, method: paper, learn: {factor: 1.5, rule: max}}
metrics:
  magnitude_bins: 4                         # no ROC reruns: issue 11's figures need none
