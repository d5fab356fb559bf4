# Written by `eha tune --profile bench` (five runs merged); see docs/bench.md.
name: tuned_bench
description: 'eha tune --controller C --profile bench (training worlds: bench random
  draws BENCH_TRAIN_SEEDS, started from the tuned set; docs/bench.md); proposed: training
  cost 0.03737 mm, 109 evaluations, 240 s; bsmcdo: training cost 0.07315 mm, 61 evaluations,
  256 s; dbc: training cost 0.6945 mm, 25 evaluations, 217 s; pidff (eha tune --controller
  pidff --profile bench --fault-cases case2-severe, issue 19: tuned on case1 alone its force
  integral fell to 141 1/s^2 and it lost the case2 leak): training cost 0.05433 mm (case1 and
  case2-severe runs), 81 evaluations, 1047 s; adrc: training cost 0.7179 mm, 50 evaluations,
  38 s'
common: {}
controllers:
  proposed:
    k1: 400.0
    gamma1: 28960.0
    eta: 1.25
    k3: 100.0
    kappa1: 339.4
    kappa2: 88.0
  bsmcdo:
    k1: 6400.0
    gamma1: 320.0
    eta: 905.1
    k3: 800.0
    kappa1: 1358.0
    kappa2: 498.0
  dbc:
    k1: 1600.0
    gamma1: 2560.0
    k3: 800.0
  pidff:
    pid_kp: 12220000.0
    pid_ki: 101800000.0
    pid_kd: 2699.0
    kf: 200.0
    kf_i: 2263.0
  adrc:
    adrc_wo: 848.5
    adrc_wc: 70.71
    kf: 1599.0
    kf_i: 0.5524
