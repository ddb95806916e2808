# The switched mechatronic system of Abboudi & Belmajdoub, "Hybrid Diagnosis
# Method Applied to Switched Mechatronic Systems", JESA 54(5), 2021, section 5:
# a DC motor drives a pump that fills a tank; an on/off valve drains it.
# Bond numbers in comments are the paper's (Figures 6 and 7).
format: hybond/1
name: dc_motor_pump_tank
description: DC motor + pump + tank with an on/off drain valve (JESA 2021, section 5)

parameters:                       # Table 3
  Ua:  {value: 48,      unit: V,          description: voltage source}
  Ra:  {value: 4,       unit: ohm,        description: armature resistance}
  La:  {value: 55e-3,   unit: H,          description: armature inductance}
  J:   {value: 43e-6,   unit: kg m^2,     description: inertia of the rotating part}
  f:   {value: 26e-5,   unit: N m s,      description: viscous friction}
  k:   {value: 0.002,   unit: V s/rad,    description: motor constant (gyrator ratio)}
  g:   {value: 9.8,     unit: m/s^2,      description: gravitational acceleration}
  S:   {value: 1,       unit: m^2,        description: tank base area}
  Cy:  {value: 1.59e-6, unit: m^3/rad,    description: pump volumetric displacement}
  R:   {value: 9.8e3,   unit: N s/m^5,    description: hydraulic resistance of the valve}
  rho: {value: 1e3,     unit: kg/m^3,     description: water density}
  # Derived parameters, as in Eq. (8)-(9). The paper takes the level l as the
  # hydraulic effort, hence the pump modulus r = Cy rho g and Rh = R/(rho g).
  r:   {value: Cy*rho*g, description: pump transformer modulus}
  Rh:  {value: R/(rho*g), description: valve resistance on the level}
  Ch:  {value: S,        description: tank capacitance on the level}

elements:
  U:      {type: Se, value: Ua}           # bond 1
  j_el:   {type: "1"}                     # common current i
  Ra:     {type: R, value: Ra}            # bond 3
  La:     {type: I, value: La}            # bond 2
  motor:  {type: GY, value: k}            # bonds 4 -> 5
  j_mech: {type: "1"}                     # common speed omega
  J:      {type: I, value: J}             # bond 6
  fr:     {type: R, value: f}             # bond 7
  pump:   {type: TF, value: r}            # bonds 8 -> 9
  j_hyd:  {type: "0"}                     # common level l
  tank:   {type: C, value: Ch}            # bond 10
  valve:  {type: "1", switch: true}       # on/off drain valve
  Rh:     {type: R, value: Rh}            # bond 11
  i:      {type: Df, unit: A}             # y1: current sensor
  omega:  {type: Df, unit: rad/s}         # y2: speed sensor
  l:      {type: De, unit: m}             # y3: level sensor

bonds:
  - U -> j_el
  - j_el -> La
  - j_el -> Ra
  - j_el -> motor
  - motor -> j_mech
  - j_mech -> J
  - j_mech -> fr
  - j_mech -> pump
  - pump -> j_hyd
  - j_hyd -> tank
  - j_hyd -> valve
  - valve -> Rh
  - j_el -> i
  - j_mech -> omega
  - j_hyd -> l

modes:                            # the paper's mode 1 and mode 2
  closed: {off: [valve]}
  open:   {}

automaton:                        # Figure 5
  initial: closed
  transitions:
    - {from: closed, to: open,   when: "l >= 1.5"}
    - {from: open,   to: closed, when: "l <= 0.8"}
