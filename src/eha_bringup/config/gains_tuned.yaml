# Written by `eha tune`; see docs/paper-mapping.md section 9.
name: tuned
description: 'eha tune --controller C (docs/paper-mapping.md section 9); proposed:
  training cost 0.005538 mm, 73 evaluations, 21 s; bsmcdo: training cost 0.004709
  mm, 109 evaluations, 28 s; dbc: training cost 0.01352 mm, 37 evaluations, 10 s;
  pidff: training cost 0.002141 mm, 91 evaluations, 298 s; adrc (issue 19: partial flow
  compensation kf_flow, a new tunable gain, for case2''s leak; eha tune --controller adrc
  --draws 12 --fault-cases case2-severe --rounds 1 --start a hand-chosen set (kf_flow 0.85,
  kf_i 289632, w_c 25; training cost 0.04709 mm)): training cost 0.03639 mm, 23 evaluations,
  901 s (docs/comparison.md)'
common: {}
controllers:
  proposed:
    k1: 200.0
    gamma1: 640.0
    eta: 2.5
    k3: 100.0
    kappa1: 0.4688
    kappa2: 88.0
  bsmcdo:
    k1: 6400.0
    gamma1: 320.0
    eta: 905.1
    k3: 800.0
    kappa1: 339.4
    kappa2: 124.5
  dbc:
    k1: 1600.0
    gamma1: 1280.0
    k3: 800.0
  pidff:
    pid_kp: 4320000.0
    pid_ki: 72000000.0
    pid_kd: 238.6
    kf: 200.0
    kf_i: 2263.0
  adrc:
    adrc_wo: 848.5
    adrc_wc: 35.36
    kf: 1131.0
    kf_i: 289600.0
    kf_flow: 0.601
