# PUMA 560 in modified (Craig) Denavit-Hartenberg form: the YAML twin of puma560.toml (same schema;
# a test keeps the two equal). Numbers: J. J. Craig, "Introduction to Robotics: Mechanics and
# Control" (PUMA 560 link parameters), also quoted by Fu, Gonzalez & Lee (1987). Row i holds
# alpha_{i-1}, a_{i-1}, theta_i (offset), d_i. Units are stated below: mm and degrees.
format: armtol-robot/1
name: puma560
convention: modified
description: PUMA 560, modified DH after Craig (a2 = 431.8 mm, a3 = 20.32 mm, d3 =
  149.09 mm, d4 = 433.07 mm); frame 0 at the shoulder.
units:
  length: mm
  angle: deg
links:
- alpha: 0.0
  a: 0.0
  theta: 0.0
  d: 0.0
  type: R
  qlim:
  - -160.0
  - 160.0
- alpha: -90.0
  a: 0.0
  theta: 0.0
  d: 0.0
  type: R
  qlim:
  - -225.0
  - 45.0
- alpha: 0.0
  a: 431.8
  theta: 0.0
  d: 149.09
  type: R
  qlim:
  - -45.0
  - 225.0
- alpha: -90.0
  a: 20.32
  theta: 0.0
  d: 433.07
  type: R
  qlim:
  - -110.0
  - 170.0
- alpha: 90.0
  a: 0.0
  theta: 0.0
  d: 0.0
  type: R
  qlim:
  - -100.0
  - 100.0
- alpha: -90.0
  a: 0.0
  theta: 0.0
  d: 0.0
  type: R
  qlim:
  - -266.0
  - 266.0
named_poses:
  ready:
  - 0.0
  - -90.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  qz:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  elbow:
  - 30.0
  - -45.0
  - 150.0
  - 0.0
  - -30.0
  - 0.0
