# Issue 11's evaluation of the hysteretic buck converter: every plant parameter drawn within
# +-5 % while the observers keep the nominal model, the scenario's sensor noise
# (models/scenarios/buck_noise.yaml), every fault class; sensor and actuator fault sizes
# and component changes in multiples of the minimal detectable size hybond's robust method
# reports.
# hybond's robust method and the paper's rules (learnt thresholds) on the same runs.
# Run it:  hybond campaign models/campaigns/buck_converter_robust.yaml --workers 2 --out campaign-buck_converter-robust
format: hybond-campaign/1
name: buck_converter_robust
description: "Hysteretic buck converter, parameters within 5 %, scenario noise: robust method vs the paper's rules"
model: ../buck_converter.yaml
runs: 1000
seed: 131
t_end: 5.0e-3            # s: ~30 switching periods
dt: 5.0e-7               # s (2 MHz)
mode0: "on"
x0: {f_L: 0.75, e_C: 5.0}
inputs:
  - {}
  - {Vs: {steps: [[0, 12], [2.5e-3, 11]]}}      # a supply sag
noise:
  - {iL: 0.01, v: 0.005}                      # models/scenarios/buck_noise.yaml
mismatch:
  tolerances: {"*": 0.05}                     # every base parameter within +-5 %
  levels: [1]
faults:
  fault_free: 0.2
  onset: {uniform: ["0.2*t_end", "0.8*t_end"]}
  classes:
    - {kind: bias, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: gain, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: stuck, output: "*"}
    - {kind: bias, input: Vs, magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: component, parameter: [R, RL], magnitude: {range: [0.5, 4], relative_to: detectable}, sign: positive}
    - {kind: stuck, switch: sw, state: [on, off], onset: {near_switch: 1.0e-4}}
diagnosers:
  - {name: robust, method: robust, options: {tolerance: 0.05}}   # the bound covers the drawn plants
  - {name: paper-learnt, method: paper, learn: {factor: 1.5, rule: max}}
metrics:
  magnitude_bins: 4                         # no ROC reruns: issue 11's figures need none
