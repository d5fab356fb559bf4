# The fault monitor's thresholds per profile, from fault-free calibration runs:
# written by `eha detect --calibrate --profile P` (docs/faults.md section 3).
ideal:
  quantile: 0.995
  margin: 1.25
  calibration_seeds:
  - 0
  - 0
  controllers:
  - dbc
  - bsmcdo
  - proposed
  trajectories:
  - vfs
  - ramp
  case: case1
  gains:
  - default
  - tuned
  duration: 30.0
  lost_tracking: []
  runs: 12
  floors:
    monitor.bias_threshold: 0.005
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.01
    monitor.cf_threshold: 1.0e-10
    monitor.rho_threshold: 0.005
  thresholds:
    monitor.cf_threshold: 1.0e-10
    monitor.rho_threshold: 0.005
    monitor.bias_threshold: 0.005
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.01
    monitor.sigma1_threshold: 16.6
  by_controller:
    bsmcdo:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.2
    dbc:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.5
    proposed:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 14.1
  trip_level_max:
    leakage: 2.4970698860661027e-11
    valve_loe: 0.00038462789903903616
    valve_bias: 3.482628276780002e-05
    position_sensor: 8.189802360136982e-06
    position_step: 0.00042587480269785493
    pressure_sensor: 13.262934069005746
  roc:
    q=0.9:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.1
      monitor.bsmcdo.cf_threshold: 1.0e-10
      monitor.bsmcdo.rho_threshold: 0.005
      monitor.bsmcdo.bias_threshold: 0.005
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.01
      monitor.bsmcdo.sigma1_threshold: 15.9
      monitor.dbc.cf_threshold: 1.0e-10
      monitor.dbc.rho_threshold: 0.005
      monitor.dbc.bias_threshold: 0.005
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.01
      monitor.dbc.sigma1_threshold: 15.9
      monitor.proposed.cf_threshold: 1.0e-10
      monitor.proposed.rho_threshold: 0.005
      monitor.proposed.bias_threshold: 0.005
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.01
      monitor.proposed.sigma1_threshold: 13.6
    q=0.95:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.4
      monitor.bsmcdo.cf_threshold: 1.0e-10
      monitor.bsmcdo.rho_threshold: 0.005
      monitor.bsmcdo.bias_threshold: 0.005
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.01
      monitor.bsmcdo.sigma1_threshold: 16.1
      monitor.dbc.cf_threshold: 1.0e-10
      monitor.dbc.rho_threshold: 0.005
      monitor.dbc.bias_threshold: 0.005
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.01
      monitor.dbc.sigma1_threshold: 16.3
      monitor.proposed.cf_threshold: 1.0e-10
      monitor.proposed.rho_threshold: 0.005
      monitor.proposed.bias_threshold: 0.005
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.01
      monitor.proposed.sigma1_threshold: 13.9
    q=0.99:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.5
      monitor.bsmcdo.cf_threshold: 1.0e-10
      monitor.bsmcdo.rho_threshold: 0.005
      monitor.bsmcdo.bias_threshold: 0.005
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.01
      monitor.bsmcdo.sigma1_threshold: 16.2
      monitor.dbc.cf_threshold: 1.0e-10
      monitor.dbc.rho_threshold: 0.005
      monitor.dbc.bias_threshold: 0.005
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.01
      monitor.dbc.sigma1_threshold: 16.5
      monitor.proposed.cf_threshold: 1.0e-10
      monitor.proposed.rho_threshold: 0.005
      monitor.proposed.bias_threshold: 0.005
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.01
      monitor.proposed.sigma1_threshold: 14.1
    q=0.995:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.6
      monitor.bsmcdo.cf_threshold: 1.0e-10
      monitor.bsmcdo.rho_threshold: 0.005
      monitor.bsmcdo.bias_threshold: 0.005
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.01
      monitor.bsmcdo.sigma1_threshold: 16.2
      monitor.dbc.cf_threshold: 1.0e-10
      monitor.dbc.rho_threshold: 0.005
      monitor.dbc.bias_threshold: 0.005
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.01
      monitor.dbc.sigma1_threshold: 16.5
      monitor.proposed.cf_threshold: 1.0e-10
      monitor.proposed.rho_threshold: 0.005
      monitor.proposed.bias_threshold: 0.005
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.01
      monitor.proposed.sigma1_threshold: 14.1
    q=1:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.6
      monitor.bsmcdo.cf_threshold: 1.0e-10
      monitor.bsmcdo.rho_threshold: 0.005
      monitor.bsmcdo.bias_threshold: 0.005
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.01
      monitor.bsmcdo.sigma1_threshold: 16.2
      monitor.dbc.cf_threshold: 1.0e-10
      monitor.dbc.rho_threshold: 0.005
      monitor.dbc.bias_threshold: 0.005
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.01
      monitor.dbc.sigma1_threshold: 16.6
      monitor.proposed.cf_threshold: 1.0e-10
      monitor.proposed.rho_threshold: 0.005
      monitor.proposed.bias_threshold: 0.005
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.01
      monitor.proposed.sigma1_threshold: 14.2
realistic:
  quantile: 0.995
  margin: 1.25
  calibration_seeds:
  - 0
  - 23
  controllers:
  - dbc
  - bsmcdo
  - proposed
  trajectories:
  - vfs
  - ramp
  - multisine
  - scurve
  case: case1
  gains:
  - tuned
  duration: 30.0
  lost_tracking: []
  runs: 288
  floors:
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.0005
    monitor.cf_threshold: 1.0e-10
    monitor.rho_threshold: 0.005
  thresholds:
    monitor.cf_threshold: 1.69e-09
    monitor.rho_threshold: 0.0233
    monitor.bias_threshold: 0.00234
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.0005
    monitor.sigma1_threshold: 18.8
  by_controller:
    bsmcdo:
      monitor.cf_threshold: 9.61e-10
      monitor.rho_threshold: 0.0197
      monitor.bias_threshold: 0.00121
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 17.3
    dbc:
      monitor.cf_threshold: 1.85e-09
      monitor.rho_threshold: 0.0248
      monitor.bias_threshold: 0.00243
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 20.2
    proposed:
      monitor.cf_threshold: 8.81e-10
      monitor.rho_threshold: 0.018
      monitor.bias_threshold: 0.00109
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 3.33
  trip_level_max:
    leakage: 1.4912781949448043e-09
    valve_loe: 0.020576699926007302
    valve_bias: 0.0019419695343608307
    position_sensor: 0.0
    position_step: 0.0
    pressure_sensor: 17.06951999152349
  roc:
    q=0.9:
      monitor.cf_threshold: 7.84e-10
      monitor.rho_threshold: 0.0147
      monitor.bias_threshold: 0.00117
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 16.7
      monitor.bsmcdo.cf_threshold: 6.75e-10
      monitor.bsmcdo.rho_threshold: 0.0143
      monitor.bsmcdo.bias_threshold: 0.000906
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.0005
      monitor.bsmcdo.sigma1_threshold: 14.6
      monitor.dbc.cf_threshold: 1.2e-09
      monitor.dbc.rho_threshold: 0.0169
      monitor.dbc.bias_threshold: 0.00194
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.0005
      monitor.dbc.sigma1_threshold: 17.7
      monitor.proposed.cf_threshold: 6.62e-10
      monitor.proposed.rho_threshold: 0.0137
      monitor.proposed.bias_threshold: 0.00085
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.0005
      monitor.proposed.sigma1_threshold: 3.01
    q=0.95:
      monitor.cf_threshold: 1.01e-09
      monitor.rho_threshold: 0.0172
      monitor.bias_threshold: 0.00154
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 17.5
      monitor.bsmcdo.cf_threshold: 7.91e-10
      monitor.bsmcdo.rho_threshold: 0.0161
      monitor.bsmcdo.bias_threshold: 0.001
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.0005
      monitor.bsmcdo.sigma1_threshold: 15.3
      monitor.dbc.cf_threshold: 1.35e-09
      monitor.dbc.rho_threshold: 0.0203
      monitor.dbc.bias_threshold: 0.00203
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.0005
      monitor.dbc.sigma1_threshold: 18.1
      monitor.proposed.cf_threshold: 7.47e-10
      monitor.proposed.rho_threshold: 0.0153
      monitor.proposed.bias_threshold: 0.000925
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.0005
      monitor.proposed.sigma1_threshold: 3.12
    q=0.99:
      monitor.cf_threshold: 1.45e-09
      monitor.rho_threshold: 0.0214
      monitor.bias_threshold: 0.00218
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 18.5
      monitor.bsmcdo.cf_threshold: 9.41e-10
      monitor.bsmcdo.rho_threshold: 0.0197
      monitor.bsmcdo.bias_threshold: 0.0012
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.0005
      monitor.bsmcdo.sigma1_threshold: 17.0
      monitor.dbc.cf_threshold: 1.84e-09
      monitor.dbc.rho_threshold: 0.0238
      monitor.dbc.bias_threshold: 0.00243
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.0005
      monitor.dbc.sigma1_threshold: 19.1
      monitor.proposed.cf_threshold: 8.69e-10
      monitor.proposed.rho_threshold: 0.0179
      monitor.proposed.bias_threshold: 0.00107
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.0005
      monitor.proposed.sigma1_threshold: 3.31
    q=0.995:
      monitor.cf_threshold: 1.69e-09
      monitor.rho_threshold: 0.0233
      monitor.bias_threshold: 0.00234
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 18.8
      monitor.bsmcdo.cf_threshold: 9.61e-10
      monitor.bsmcdo.rho_threshold: 0.0197
      monitor.bsmcdo.bias_threshold: 0.00121
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.0005
      monitor.bsmcdo.sigma1_threshold: 17.3
      monitor.dbc.cf_threshold: 1.85e-09
      monitor.dbc.rho_threshold: 0.0248
      monitor.dbc.bias_threshold: 0.00243
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.0005
      monitor.dbc.sigma1_threshold: 20.2
      monitor.proposed.cf_threshold: 8.81e-10
      monitor.proposed.rho_threshold: 0.018
      monitor.proposed.bias_threshold: 0.00109
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.0005
      monitor.proposed.sigma1_threshold: 3.33
    q=1:
      monitor.cf_threshold: 1.86e-09
      monitor.rho_threshold: 0.0257
      monitor.bias_threshold: 0.00243
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 21.3
      monitor.bsmcdo.cf_threshold: 9.8e-10
      monitor.bsmcdo.rho_threshold: 0.0198
      monitor.bsmcdo.bias_threshold: 0.00123
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.0005
      monitor.bsmcdo.sigma1_threshold: 17.6
      monitor.dbc.cf_threshold: 1.86e-09
      monitor.dbc.rho_threshold: 0.0257
      monitor.dbc.bias_threshold: 0.00243
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.0005
      monitor.dbc.sigma1_threshold: 21.3
      monitor.proposed.cf_threshold: 8.93e-10
      monitor.proposed.rho_threshold: 0.0182
      monitor.proposed.bias_threshold: 0.0011
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.0005
      monitor.proposed.sigma1_threshold: 3.35
bench:
  quantile: 0.995
  margin: 1.25
  calibration_seeds:
  - 0
  - 11
  controllers:
  - dbc
  - bsmcdo
  - proposed
  trajectories:
  - vfs
  - ramp
  - multisine
  - scurve
  case: case1
  gains:
  - tuned_bench
  duration: 30.0
  lost_tracking: []
  runs: 144
  floors:
    monitor.bias_threshold: 0.005
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.0005
    monitor.cf_threshold: 1.0e-10
    monitor.rho_threshold: 0.005
  thresholds:
    monitor.cf_threshold: 2.23e-09
    monitor.rho_threshold: 0.321
    monitor.bias_threshold: 0.0305
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.0005
    monitor.sigma1_threshold: 191.0
  by_controller:
    bsmcdo:
      monitor.cf_threshold: 2.28e-09
      monitor.rho_threshold: 0.242
      monitor.bias_threshold: 0.031
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 176.0
    dbc:
      monitor.cf_threshold: 1.49e-09
      monitor.rho_threshold: 0.236
      monitor.bias_threshold: 0.0216
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 191.0
    proposed:
      monitor.cf_threshold: 1.72e-09
      monitor.rho_threshold: 0.323
      monitor.bias_threshold: 0.0271
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 153.0
  trip_level_max:
    leakage: 1.8473959318897333e-09
    valve_loe: 0.25902249753090256
    valve_bias: 0.02499081629963358
    position_sensor: 0.0
    position_step: 0.0
    pressure_sensor: 153.06965378191921
  roc:
    q=0.9:
      monitor.cf_threshold: 1.4e-09
      monitor.rho_threshold: 0.152
      monitor.bias_threshold: 0.0189
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 147.0
      monitor.bsmcdo.cf_threshold: 1.97e-09
      monitor.bsmcdo.rho_threshold: 0.135
      monitor.bsmcdo.bias_threshold: 0.022
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.0005
      monitor.bsmcdo.sigma1_threshold: 133.0
      monitor.dbc.cf_threshold: 9.18e-10
      monitor.dbc.rho_threshold: 0.112
      monitor.dbc.bias_threshold: 0.0135
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.0005
      monitor.dbc.sigma1_threshold: 156.0
      monitor.proposed.cf_threshold: 1.29e-09
      monitor.proposed.rho_threshold: 0.22
      monitor.proposed.bias_threshold: 0.0187
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.0005
      monitor.proposed.sigma1_threshold: 146.0
    q=0.95:
      monitor.cf_threshold: 1.89e-09
      monitor.rho_threshold: 0.219
      monitor.bias_threshold: 0.0223
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 154.0
      monitor.bsmcdo.cf_threshold: 2.07e-09
      monitor.bsmcdo.rho_threshold: 0.151
      monitor.bsmcdo.bias_threshold: 0.0231
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.0005
      monitor.bsmcdo.sigma1_threshold: 145.0
      monitor.dbc.cf_threshold: 1.16e-09
      monitor.dbc.rho_threshold: 0.13
      monitor.dbc.bias_threshold: 0.0146
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.0005
      monitor.dbc.sigma1_threshold: 184.0
      monitor.proposed.cf_threshold: 1.44e-09
      monitor.proposed.rho_threshold: 0.285
      monitor.proposed.bias_threshold: 0.0213
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.0005
      monitor.proposed.sigma1_threshold: 149.0
    q=0.99:
      monitor.cf_threshold: 2.14e-09
      monitor.rho_threshold: 0.313
      monitor.bias_threshold: 0.0293
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 188.0
      monitor.bsmcdo.cf_threshold: 2.26e-09
      monitor.bsmcdo.rho_threshold: 0.234
      monitor.bsmcdo.bias_threshold: 0.0308
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.0005
      monitor.bsmcdo.sigma1_threshold: 175.0
      monitor.dbc.cf_threshold: 1.44e-09
      monitor.dbc.rho_threshold: 0.231
      monitor.dbc.bias_threshold: 0.0202
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.0005
      monitor.dbc.sigma1_threshold: 191.0
      monitor.proposed.cf_threshold: 1.69e-09
      monitor.proposed.rho_threshold: 0.322
      monitor.proposed.bias_threshold: 0.026
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.0005
      monitor.proposed.sigma1_threshold: 153.0
    q=0.995:
      monitor.cf_threshold: 2.23e-09
      monitor.rho_threshold: 0.321
      monitor.bias_threshold: 0.0305
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 191.0
      monitor.bsmcdo.cf_threshold: 2.28e-09
      monitor.bsmcdo.rho_threshold: 0.242
      monitor.bsmcdo.bias_threshold: 0.031
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.0005
      monitor.bsmcdo.sigma1_threshold: 176.0
      monitor.dbc.cf_threshold: 1.49e-09
      monitor.dbc.rho_threshold: 0.236
      monitor.dbc.bias_threshold: 0.0216
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.0005
      monitor.dbc.sigma1_threshold: 191.0
      monitor.proposed.cf_threshold: 1.72e-09
      monitor.proposed.rho_threshold: 0.323
      monitor.proposed.bias_threshold: 0.0271
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.0005
      monitor.proposed.sigma1_threshold: 153.0
    q=1:
      monitor.cf_threshold: 2.31e-09
      monitor.rho_threshold: 0.324
      monitor.bias_threshold: 0.0312
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 191.0
      monitor.bsmcdo.cf_threshold: 2.31e-09
      monitor.bsmcdo.rho_threshold: 0.251
      monitor.bsmcdo.bias_threshold: 0.0312
      monitor.bsmcdo.kin_threshold: 0.0005
      monitor.bsmcdo.kin_spike: 0.0005
      monitor.bsmcdo.sigma1_threshold: 177.0
      monitor.dbc.cf_threshold: 1.53e-09
      monitor.dbc.rho_threshold: 0.241
      monitor.dbc.bias_threshold: 0.0231
      monitor.dbc.kin_threshold: 0.0005
      monitor.dbc.kin_spike: 0.0005
      monitor.dbc.sigma1_threshold: 191.0
      monitor.proposed.cf_threshold: 1.75e-09
      monitor.proposed.rho_threshold: 0.324
      monitor.proposed.bias_threshold: 0.0281
      monitor.proposed.kin_threshold: 0.0005
      monitor.proposed.kin_spike: 0.0005
      monitor.proposed.sigma1_threshold: 154.0
