# Monte Carlo evaluation on a motor driving a load through a centrifugal clutch (models/drivetrain_clutch.yaml).
# Run it:  hybond campaign models/campaigns/drivetrain_clutch.yaml --workers 2
format: hybond-campaign/1
name: drivetrain_clutch
description: "Drivetrain with a centrifugal clutch: sensor, supply, friction and clutch faults"
model: ../drivetrain_clutch.yaml
runs: 200
seed: 21
t_end: 4.0               # s
dt: 5.0e-4               # s (2 kHz)
mode0: open
inputs:
  - {V: {steps: [[0, 24], [1.2, 6], [2.0, 24], [3.2, 6]]}}   # run, idle, run, idle
  - {V: {steps: [[0, 24], [2.0, 6]]}}
noise:
  - {}
  - {i: 0.1, w1: 0.5, w2: 0.5}
mismatch:
  tolerances: {Ra: 0.02, La: 0.02, K: 0.01, J1: 0.02, J2: 0.02, b1: 0.05, b2: 0.05}
  levels: [0, 1]
faults:
  fault_free: 0.25
  onset: {uniform: ["0.1*t_end", "0.8*t_end"]}
  classes:
    - {kind: bias, output: "*", magnitude: {range: [0.005, 0.1], relative_to: signal}}
    - {kind: drift, output: "*", magnitude: {range: [0.01, 0.1], relative_to: signal}}
    - {kind: gain, output: "*", magnitude: [0.02, 0.3]}
    - {kind: stuck, output: "*"}
    - {kind: dropout, output: "*", duration: [0.02, 0.5]}
    - {kind: bias, input: V, magnitude: {range: [0.02, 0.2], relative_to: signal}}
    - {kind: component, parameter: [Ra, b1, b2], magnitude: {range: [0.1, 0.9], relative_to: nominal}}
    - {kind: stuck, switch: clutch, state: [on, off], onset: {near_switch: 0.1}}
diagnosers:
  - {name: paper, method: paper, learn: {factor: 1.5, rule: max}}
  - {name: robust, method: robust, options: {tolerance: 0.05}}   # covers the mismatch tolerances
  - {name: hybond, method: default, learn: {factor: 1.5, rule: max}, roc: false}
metrics:
  roc_scales: [0.5, 1, 2, 4]
