# Written by `eha tune`; see docs/paper-mapping.md section 9.
name: tuned
description: 'eha tune --controller C (docs/paper-mapping.md section 9); proposed:
  cost 0.005098 mm, 85 evaluations, 84 s; bsmcdo: cost 0.002895 mm, 73 evaluations,
  108 s; dbc: cost 0.0111 mm, 37 evaluations, 58 s'
common: {}
controllers:
  proposed:
    k1: 282.8
    gamma1: 113.1
    eta: 2.5
    k3: 100.0
    kappa1: 120.0
    kappa2: 88.0
  bsmcdo:
    k1: 3200.0
    gamma1: 1280.0
    eta: 640.0
    k3: 1600.0
    kappa1: 960.0
    kappa2: 44.0
  dbc:
    k1: 6400.0
    gamma1: 2560.0
    k3: 400.0
