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
    monitor.sigma1_threshold: 16.9
  trip_level_max:
    leakage: 2.4970698860661027e-11
    valve_loe: 0.00038462789903903616
    valve_bias: 3.482628276780002e-05
    position_sensor: 8.189802360136982e-06
    position_step: 0.00042587480269785493
    pressure_sensor: 13.537198328500667
  roc:
    q=0.9:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.3
    q=0.95:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.6
    q=0.99:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.9
    q=0.995:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.9
    q=1:
      monitor.cf_threshold: 1.0e-10
      monitor.rho_threshold: 0.005
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.01
      monitor.sigma1_threshold: 16.9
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
  case: case1
  gains:
  - tuned
  duration: 30.0
  runs: 144
  lost_tracking: []
  floors:
    monitor.bias_threshold: 0.005
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.0005
    monitor.cf_threshold: 1.0e-10
    monitor.rho_threshold: 0.005
  thresholds:
    monitor.cf_threshold: 1.84e-09
    monitor.rho_threshold: 0.0196
    monitor.bias_threshold: 0.005
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.0005
    monitor.sigma1_threshold: 15.1
  trip_level_max:
    leakage: 1.4912781949448043e-09
    valve_loe: 0.01608837511691963
    valve_bias: 0.0019419695343608307
    position_sensor: 0.0
    position_step: 0.0
    pressure_sensor: 12.450620244283586
  roc:
    q=0.9:
      monitor.cf_threshold: 5.73e-10
      monitor.rho_threshold: 0.00782
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 14.0
    q=0.95:
      monitor.cf_threshold: 1.12e-09
      monitor.rho_threshold: 0.0131
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 14.3
    q=0.99:
      monitor.cf_threshold: 1.67e-09
      monitor.rho_threshold: 0.0184
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 14.8
    q=0.995:
      monitor.cf_threshold: 1.84e-09
      monitor.rho_threshold: 0.0196
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 15.1
    q=1:
      monitor.cf_threshold: 1.86e-09
      monitor.rho_threshold: 0.0201
      monitor.bias_threshold: 0.005
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 15.6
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
    monitor.bias_threshold: 0.005
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.0005
    monitor.cf_threshold: 1.0e-10
    monitor.rho_threshold: 0.005
  thresholds:
    monitor.cf_threshold: 2.02e-09
    monitor.rho_threshold: 0.198
    monitor.bias_threshold: 0.028
    monitor.kin_threshold: 0.0005
    monitor.kin_spike: 0.0005
    monitor.sigma1_threshold: 185.0
  trip_level_max:
    leakage: 1.6495428448404106e-09
    valve_loe: 0.1759079765039624
    valve_bias: 0.02499081629963358
    position_sensor: 0.0
    position_step: 0.0
    pressure_sensor: 148.93497316323487
  roc:
    q=0.9:
      monitor.cf_threshold: 1.15e-09
      monitor.rho_threshold: 0.0896
      monitor.bias_threshold: 0.0145
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 151.0
    q=0.95:
      monitor.cf_threshold: 1.45e-09
      monitor.rho_threshold: 0.125
      monitor.bias_threshold: 0.0213
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 164.0
    q=0.99:
      monitor.cf_threshold: 1.98e-09
      monitor.rho_threshold: 0.176
      monitor.bias_threshold: 0.0248
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 184.0
    q=0.995:
      monitor.cf_threshold: 2.02e-09
      monitor.rho_threshold: 0.198
      monitor.bias_threshold: 0.028
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 185.0
    q=1:
      monitor.cf_threshold: 2.06e-09
      monitor.rho_threshold: 0.22
      monitor.bias_threshold: 0.0312
      monitor.kin_threshold: 0.0005
      monitor.kin_spike: 0.0005
      monitor.sigma1_threshold: 186.0
