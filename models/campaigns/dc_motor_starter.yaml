# Monte Carlo evaluation on a DC motor starter with two resistor sections (models/dc_motor_starter.yaml).
# Run it:  hybond campaign models/campaigns/dc_motor_starter.yaml --workers 2
format: hybond-campaign/1
name: dc_motor_starter
description: "DC motor starter (3 modes, 4 outputs): sensor, supply, resistor and contactor faults"
model: ../dc_motor_starter.yaml
runs: 200
seed: 41
t_end: 9.0               # s
dt: 1.0e-3               # s
mode0: start1
inputs:
  - {U: {steps: [[0, 24], [4.0, 0], [5.5, 24]]}}   # start, stop, start again
  - {U: 24}
noise:
  - {}
  - {i: 0.05, w: 0.2, vs: 0.02, vt: 0.02}
mismatch:
  tolerances: {R1: 0.02, R2: 0.02, Ra: 0.02, La: 0.02, J: 0.02, b: 0.05}
  levels: [0, 1]
faults:
  fault_free: 0.25
  onset: {uniform: [0.5, "0.8*t_end"]}
  classes:
    - {kind: bias, output: "*", magnitude: {range: [0.005, 0.1], relative_to: signal}}
    - {kind: drift, output: "*", magnitude: {range: [0.005, 0.05], relative_to: signal}}
    - {kind: gain, output: "*", magnitude: [0.02, 0.3]}
    - {kind: stuck, output: "*"}
    - {kind: dropout, output: "*", duration: [0.05, 1.0]}
    - {kind: bias, input: U, magnitude: {range: [0.02, 0.2], relative_to: signal}}
    - {kind: component, parameter: [R1, R2, Ra, b], magnitude: {range: [0.1, 0.9], relative_to: nominal}}
    - {kind: stuck, switch: [byp1, byp2], state: [on, off], onset: {near_switch: 0.2}}
diagnosers:
  - {name: paper, method: paper, learn: {factor: 1.5, rule: max}}
  - {name: robust, method: robust, options: {tolerance: 0.05}}   # covers the mismatch tolerances
  - {name: hybond, method: default, learn: {factor: 1.5, rule: max}, roc: false}
metrics:
  roc_scales: [0.5, 1, 2, 4]
