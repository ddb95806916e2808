# Supply voltage at 90 % from t = 5 s
format: hybond-scenario/1
name: paper_actuator_gain
description: "Supply voltage at 90 % from t = 5 s"
model: ../dc_motor_pump_tank.yaml
t_end: 10          # s, as in the paper's Figures 12-17
dt: 1.0e-3         # s
mode0: closed      # valve closed, system at rest (x0 = 0)
faults:
  - {kind: gain, input: U, start: 5.0, factor: 0.9}
diagnosis:                 # read by the diagnosis package (hybond diagnose)
  poles: ["-70+1j", "-70-1j", -70]              # Eq. (23), every observer
  thresholds: {i: 0.03, omega: 0.1, l: 0.03}    # Table 4 (T_1j, T_2j)
