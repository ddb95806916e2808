# Issue 11's evaluation of the paper's system (Abboudi & Belmajdoub, JESA 2021):
# every plant parameter drawn within +-5 % while the observers keep the nominal
# model, the scenario's sensor noise (models/scenarios/paper_noise.yaml), every
# fault class; sensor, actuator and component fault sizes in multiples of the
# minimal detectable size hybond's robust method reports. hybond's robust method and
# the paper's rules (learnt thresholds) on the same runs.
# Run it:  hybond campaign models/campaigns/paper_robust.yaml --workers 2 --out campaign-paper-robust
format: hybond-campaign/1
name: paper_robust
description: "Paper's system, parameters within 5 %, scenario noise: robust method vs the paper's rules"
model: ../dc_motor_pump_tank.yaml
runs: 1000
seed: 2111
t_end: 10                 # s, as in the paper's Figures 12-17
dt: 1.0e-3                # s
mode0: closed
inputs:
  - {U: 48}
  - {U: {steps: [[0, 48], [6, 44]]}}
noise:
  - {i: 0.05, omega: 0.5, l: 0.005}           # models/scenarios/paper_noise.yaml
mismatch:
  tolerances: {"*": 0.05}                     # every base parameter within +-5 %
  levels: [1]
faults:
  fault_free: 0.2
  onset: {uniform: [2, "0.8*t_end"]}
  classes:
    - {kind: bias, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: drift, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: gain, output: "*", magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: stuck, output: "*"}
    - {kind: bias, input: U, magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: gain, input: U, magnitude: {range: [0.5, 4], relative_to: detectable}}
    - {kind: component, parameter: [Ra, f, R], magnitude: {range: [0.5, 4], relative_to: detectable}, sign: positive}
    - {kind: stuck, switch: valve, state: [on, off], onset: {near_switch: 0.3}}
diagnosers:
  - name: robust
    method: robust
    options: {tolerance: 0.05}                # the bound covers the drawn plants
  - name: paper-learnt
    method: paper
    poles: ["-70+1j", "-70-1j", -70]
    learn: {factor: 1.5, rule: max}
metrics:
  roc_scales: [0.5, 1, 2, 4]
  magnitude_bins: 4
