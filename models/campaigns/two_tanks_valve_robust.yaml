# Issue 11's evaluation of the two tanks with a switched valve: every plant parameter drawn within
# +-5 % while the observers keep the nominal model, the scenario's sensor noise
# (models/scenarios/two_tanks_noise.yaml), every fault class; sensor and actuator fault sizes
# and component changes in multiples of the minimal detectable size hybond's robust method
# reports.
# hybond's robust method and the paper's rules (learnt thresholds) on the same runs.
# Run it:  hybond campaign models/campaigns/two_tanks_valve_robust.yaml --workers 2 --out campaign-two_tanks_valve-robust
format: hybond-campaign/1
name: two_tanks_valve_robust
description: "Two tanks with a switched valve, parameters within 5 %, scenario noise: robust method vs the paper's rules"
model: ../two_tanks_valve.yaml
runs: 1000
seed: 111
t_end: 120               # s: three valve cycles
dt: 0.1                  # s
mode0: closed
x0: {e_T1: 0.35, e_T2: 0.0}
inputs:
  - {}                                          # the pump's nominal flow
  - {Q1: {steps: [[0, 6.0e-5], [60, 5.0e-5]]}}  # the pump slows down at 60 s
noise:
  - {h1: 0.001, h2: 0.001}                    # models/scenarios/two_tanks_noise.yaml
mismatch:
  tolerances: {"*": 0.05}                     # every base parameter within +-5 %
  levels: [1]
faults:
  fault_free: 0.2
  onset: {uniform: ["0.15*t_end", "0.8*t_end"]}
  classes:
    - {kind: bias, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: drift, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: gain, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: stuck, output: "*"}
    - {kind: gain, input: Q1, magnitude: {range: [0.5, 4], relative_to: detectable}, sign: negative}
    - {kind: component, parameter: [R1, R2, R13], magnitude: {range: [0.5, 4], relative_to: detectable}, sign: positive}
    - {kind: stuck, switch: valve, state: [on, off], onset: {near_switch: 5}}
diagnosers:
  - {name: robust, method: robust, options: {tolerance: 0.05}}   # the bound covers the drawn plants
  - {name: paper-learnt, method: paper, learn: {factor: 1.5, rule: max}}
metrics:
  magnitude_bins: 4                         # no ROC reruns: issue 11's figures need none
