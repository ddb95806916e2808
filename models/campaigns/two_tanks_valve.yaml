# Monte Carlo evaluation on two tanks joined by an on/off valve (Sim3Tanks-like, models/two_tanks_valve.yaml).
# Run it:  hybond campaign models/campaigns/two_tanks_valve.yaml --workers 2
format: hybond-campaign/1
name: two_tanks_valve
description: "Two tanks with a switched connecting valve: level sensor, pump, outlet and valve faults"
model: ../two_tanks_valve.yaml
runs: 200
seed: 11
t_end: 120               # s: three valve cycles
dt: 0.1                  # s
mode0: closed
x0: {e_T1: 0.35, e_T2: 0.0}
inputs:
  - {}                                          # the pump's nominal flow
  - {Q1: {steps: [[0, 6.0e-5], [60, 5.0e-5]]}}  # the pump slows down at 60 s
noise:
  - {}
  - {h1: 0.001, h2: 0.001}                      # 1 mm
mismatch:
  tolerances: {R1: 0.02, R13: 0.02, R2: 0.02, A1: 0.01, A2: 0.01}
  levels: [0, 1]
faults:
  fault_free: 0.25
  onset: {uniform: ["0.15*t_end", "0.8*t_end"]}
  classes:
    - {kind: bias, output: "*", magnitude: {range: [0.005, 0.1], relative_to: signal}}
    - {kind: drift, output: "*", magnitude: {range: [0.0005, 0.005], relative_to: signal}}
    - {kind: gain, output: "*", magnitude: [0.02, 0.3]}
    - {kind: stuck, output: "*"}
    - {kind: dropout, output: "*", duration: [1, 20]}
    - {kind: gain, input: Q1, magnitude: [0.05, 0.4], sign: negative}
    - {kind: component, parameter: [R1, R2, R13], magnitude: {range: [0.1, 0.9], relative_to: nominal}}
    - {kind: stuck, switch: valve, state: [on, off], onset: {near_switch: 5}}
diagnosers:
  - {name: paper, method: paper, learn: {factor: 1.5, rule: max}}
  - {name: robust, method: robust, options: {tolerance: 0.02}}   # covers the mismatch tolerances
  - {name: hybond, method: default, learn: {factor: 1.5, rule: max}, roc: false}
metrics:
  roc_scales: [0.5, 1, 2, 4]
