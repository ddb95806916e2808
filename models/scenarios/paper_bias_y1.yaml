# The paper's system with a bias on the current sensor y1 = i from t = 4 s (section 5.4, Figure 14)
format: hybond-scenario/1
name: paper_bias_y1
description: "The paper's system with a bias on the current sensor y1 = i from t = 4 s (section 5.4, Figure 14)"
model: ../dc_motor_pump_tank.yaml
t_end: 10          # s, as in the paper's Figures 12-17
dt: 1.0e-3         # s
mode0: closed      # valve closed, system at rest (x0 = 0)
faults:
  # The paper gives the onset (4 s) but not the size; 0.5 A is ~4 % of the
  # 12 A steady current and well above the residual thresholds of Table 4.
  - {kind: bias, output: i, start: 4.0, offset: 0.5}
diagnosis:                 # read by the diagnosis package (hybond diagnose)
  poles: ["-70+1j", "-70-1j", -70]              # Eq. (23), every observer
  thresholds: {i: 0.03, omega: 0.1, l: 0.03}    # Table 4 (T_1j, T_2j)
