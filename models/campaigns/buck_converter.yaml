# Monte Carlo evaluation on a hysteretic buck converter (models/buck_converter.yaml, ~5.9 kHz switching).
# Run it:  hybond campaign models/campaigns/buck_converter.yaml --workers 2
format: hybond-campaign/1
name: buck_converter
description: "Hysteretic buck converter: sensor, supply, load and transistor faults"
model: ../buck_converter.yaml
runs: 200
seed: 31
t_end: 5.0e-3            # s: ~30 switching periods
dt: 5.0e-7               # s (2 MHz)
mode0: "on"
x0: {f_L: 0.75, e_C: 5.0}
inputs:
  - {}
  - {Vs: {steps: [[0, 12], [2.5e-3, 11]]}}      # a supply sag
noise:
  - {}
  - {iL: 0.01, v: 0.005}
mismatch:
  tolerances: {L: 0.05, C: 0.05, R: 0.02, RL: 0.1}
  levels: [0, 1]
faults:
  fault_free: 0.25
  onset: {uniform: ["0.2*t_end", "0.8*t_end"]}
  classes:
    - {kind: bias, output: "*", magnitude: {range: [0.005, 0.1], relative_to: signal}}
    - {kind: gain, output: "*", magnitude: [0.02, 0.3]}
    - {kind: stuck, output: "*"}
    - {kind: dropout, output: "*", duration: ["0.02*t_end", "0.2*t_end"]}
    - {kind: bias, input: Vs, magnitude: {range: [0.02, 0.2], relative_to: signal}}
    - {kind: component, parameter: [R, RL], magnitude: {range: [0.1, 0.9], relative_to: nominal}}
    - {kind: stuck, switch: sw, state: [on, off], onset: {near_switch: 1.0e-4}}
diagnosers:
  - {name: paper, method: paper, learn: {factor: 1.5, rule: max}}
  - {name: robust, method: robust, options: {tolerance: 0.1}}   # covers the mismatch tolerances
  - {name: hybond, method: default, learn: {factor: 1.5, rule: max}, roc: false}
metrics:
  roc_scales: [0.5, 1, 2, 4]
