# Monte Carlo evaluation of the paper's system (Abboudi & Belmajdoub, JESA 2021):
# the paper's decision rules, hybond's robust method and hybond's rewind method
# on the same runs. ROC reruns (thresholds x scale) for the paper's rules only:
# the robust method sets its own bounds, and rewind's reruns would cost 3 more
# decision passes per run (see docs/evaluation.md, throughput).
# Run it:  hybond campaign models/campaigns/paper.yaml --workers 2 --out campaign-paper
format: hybond-campaign/1
name: paper
description: "DC motor + pump + tank with an on/off valve: sensor, actuator, component and valve faults"
model: ../dc_motor_pump_tank.yaml
runs: 200
seed: 2021
t_end: 10                 # s, as in the paper's Figures 12-17
dt: 1.0e-3                # s
mode0: closed             # valve closed, system at rest
inputs:                   # input profiles, one drawn per run
  - {U: 48}                                   # the paper's supply
  - {U: {steps: [[0, 48], [6, 44]]}}          # a supply drop at 6 s
noise:                    # noise levels, one drawn per run (std per output, output units)
  - {}                                        # noise-free
  - {i: 0.005, omega: 0.05, l: 0.0005}        # ~0.05 % of each output's range
mismatch:                 # the plant is off nominal, the observers keep the nominal model
  tolerances: {Ra: 0.01, La: 0.01, J: 0.01, f: 0.02, R: 0.01}   # relative half-widths
  levels: [0, 1]          # fraction of the tolerances, one drawn per run
faults:
  fault_free: 0.25
  onset: {uniform: [2, "0.8*t_end"]}
  classes:
    - {kind: bias, output: "*", magnitude: {range: [0.005, 0.1], relative_to: signal}}
    - {kind: drift, output: "*", magnitude: {range: [0.005, 0.05], relative_to: signal}}
    - {kind: gain, output: "*", magnitude: [0.02, 0.3]}
    - {kind: stuck, output: "*"}
    - {kind: dropout, output: "*", duration: [0.05, 1.0]}
    - {kind: bias, input: U, magnitude: {range: [0.02, 0.2], relative_to: signal}}
    - {kind: gain, input: U, magnitude: [0.02, 0.2], sign: negative}
    - {kind: component, parameter: [Ra, f, R], magnitude: {range: [0.05, 0.5], relative_to: nominal}}
    - {kind: stuck, switch: valve, state: [on, off], onset: {near_switch: 0.3}}
diagnosers:
  - name: paper
    method: paper
    poles: ["-70+1j", "-70-1j", -70]            # Eq. (23)
    thresholds: {i: 0.03, omega: 0.1, l: 0.03}  # Table 4
  - name: paper-learnt
    method: paper
    poles: ["-70+1j", "-70-1j", -70]
    learn: {factor: 1.5, rule: max}             # per noise level, from fault-free nominal runs
  - name: robust
    method: robust
    options: {tolerance: 0.02}                  # covers the mismatch tolerances below
  - name: hybond
    method: default
    learn: {factor: 1.5, rule: max}
    roc: false
metrics:
  roc_scales: [0.5, 1, 2, 4]
  magnitude_bins: 5
