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
  runs: 12
  lost_tracking: []
  floors:
    monitor.bias_threshold: 0.1
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.01
  thresholds:
    monitor.cf_threshold: 1.1e-10
    monitor.rho_threshold: 0.262
    monitor.bias_threshold: 0.1
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.01
    monitor.sigma1_threshold: 18.9
  trip_level_max:
    leakage: 8.849910470783969e-11
    valve_loe: 0.21047598931769917
    valve_bias: 0.006620935921803087
    position_sensor: 8.189802360136982e-06
    position_step: 0.00042587480269785493
    pressure_sensor: 15.119529388445361
  roc:
    q=0.9:
      monitor.cf_threshold: 9.99e-11
      monitor.rho_threshold: 0.227
      monitor.bias_threshold: 0.1
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 18.7
    q=0.95:
      monitor.cf_threshold: 1.05e-10
      monitor.rho_threshold: 0.257
      monitor.bias_threshold: 0.1
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 18.8
    q=0.99:
      monitor.cf_threshold: 1.1e-10
      monitor.rho_threshold: 0.262
      monitor.bias_threshold: 0.1
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 18.9
    q=0.995:
      monitor.cf_threshold: 1.1e-10
      monitor.rho_threshold: 0.262
      monitor.bias_threshold: 0.1
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 18.9
    q=1:
      monitor.cf_threshold: 1.11e-10
      monitor.rho_threshold: 0.263
      monitor.bias_threshold: 0.1
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 18.9
realistic:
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
  case: case1
  gains:
  - tuned
  duration: 30.0
  runs: 72
  lost_tracking: []
  floors:
    monitor.bias_threshold: 0.005
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.01
  thresholds:
    monitor.cf_threshold: 1.18e-09
    monitor.rho_threshold: 0.0151
    monitor.bias_threshold: 0.005
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.01
    monitor.sigma1_threshold: 16.2
  trip_level_max:
    leakage: 9.541127609268753e-10
    valve_loe: 0.012232627857751588
    valve_bias: 0.0023310045382985674
    position_sensor: 0.0
    position_step: 0.0
    pressure_sensor: 12.99782252551029
  roc:
    q=0.9:
      monitor.cf_threshold: 6.13e-10
      monitor.rho_threshold: 0.00835
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 15.7
    q=0.95:
      monitor.cf_threshold: 9.22e-10
      monitor.rho_threshold: 0.0112
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.0
    q=0.99:
      monitor.cf_threshold: 1.17e-09
      monitor.rho_threshold: 0.0148
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.2
    q=0.995:
      monitor.cf_threshold: 1.18e-09
      monitor.rho_threshold: 0.0151
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.2
    q=1:
      monitor.cf_threshold: 1.19e-09
      monitor.rho_threshold: 0.0153
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.2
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
  case: case1
  gains:
  - tuned_bench
  duration: 30.0
  runs: 72
  lost_tracking: []
  floors:
    monitor.bias_threshold: 0.1
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.01
  thresholds:
    monitor.cf_threshold: 2.77e-08
    monitor.rho_threshold: 1.0
    monitor.bias_threshold: 0.434
    monitor.kin_threshold: 0.00202
    monitor.kin_spike: 0.0566
    monitor.sigma1_threshold: 2850.0
  trip_level_max:
    leakage: 2.23025696802552e-08
    valve_loe: 0.8439128909390827
    valve_bias: 0.37659395010457614
    position_sensor: 0.001650441520548988
    position_step: 0.04554910020333432
    pressure_sensor: 2283.7239843349703
  roc:
    q=0.9:
      monitor.cf_threshold: 1.63e-08
      monitor.rho_threshold: 0.854
      monitor.bias_threshold: 0.257
      monitor.kin_threshold: 0.00152
      monitor.kin_spike: 0.0423
      monitor.sigma1_threshold: 2640.0
    q=0.95:
      monitor.cf_threshold: 2.06e-08
      monitor.rho_threshold: 0.904
      monitor.bias_threshold: 0.295
      monitor.kin_threshold: 0.00161
      monitor.kin_spike: 0.0479
      monitor.sigma1_threshold: 2730.0
    q=0.99:
      monitor.cf_threshold: 2.74e-08
      monitor.rho_threshold: 0.996
      monitor.bias_threshold: 0.397
      monitor.kin_threshold: 0.00197
      monitor.kin_spike: 0.0562
      monitor.sigma1_threshold: 2840.0
    q=0.995:
      monitor.cf_threshold: 2.77e-08
      monitor.rho_threshold: 1.0
      monitor.bias_threshold: 0.434
      monitor.kin_threshold: 0.00202
      monitor.kin_spike: 0.0566
      monitor.sigma1_threshold: 2850.0
    q=1:
      monitor.cf_threshold: 2.79e-08
      monitor.rho_threshold: 1.0
      monitor.bias_threshold: 0.471
      monitor.kin_threshold: 0.00206
      monitor.kin_spike: 0.0569
      monitor.sigma1_threshold: 2850.0
