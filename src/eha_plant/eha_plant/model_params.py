"""Parameter rows of the plant block (pure data, no ROS) and the physical ``plant.*`` rows.

The plant simulates with ``plant.*`` (Table 1 + C0); the observers and loops use the same rows
as their nominal model.
"""

from eha_common.params import COMMON_PARAMS, ParamSpec, Values

from eha_plant.disturbance import LumpedDisturbance
from eha_plant.faults import param_rows as fault_rows
from eha_plant.parameters import PlantParameters

_T1 = PlantParameters()

#: The plant's physical parameters (Table 1 + C0). The plant node simulates with them; the
#: observers and loops use them as their nominal model (one YAML entry serves all nodes).
PLANT_MODEL_PARAMS = (
    ParamSpec('plant.beta_e', _T1.beta_e, 'Effective bulk modulus beta_e [Pa] (Table 1).',
              min=1e6, max=1e11),
    ParamSpec('plant.ks', _T1.ks, 'Valve flow gain ks [m^3/s/V/Pa^0.5] (Table 1).',
              min=1e-12, max=1e-4),
    ParamSpec('plant.kb', _T1.kb, 'Viscous damping kb [N s/m] (Table 1).', min=1e-6, max=1e7),
    ParamSpec('plant.m', _T1.m, 'Moving mass m [kg] (Table 1).', min=1e-3, max=1e5),
    ParamSpec('plant.A', _T1.A, 'Piston area A [m^2] (Table 1).', min=1e-6, max=1.0),
    ParamSpec('plant.Ps', _T1.Ps, 'Supply pressure Ps [Pa] (Table 1).', min=1e5, max=1e9),
    ParamSpec('plant.Vc', _T1.Vc, 'Control volume Vc [m^3] (Table 1).', min=1e-8, max=1.0),
    ParamSpec('plant.Pr', _T1.Pr, 'Return pressure Pr [Pa] (Table 1; eq. 2 does not use it).',
              min=1.0, max=1e8),
    ParamSpec('plant.C0', _T1.C0, 'Nominal internal leakage C0 [m^3/(s Pa)].',
              min=1e-20, max=1e-6),
)


def plant_parameters(values: Values) -> PlantParameters:
    """PlantParameters from the ``plant.*`` entries of a parameter dict (validated)."""
    return PlantParameters(**{k.split('.', 1)[1]: v for k, v in values.items()
                              if k.startswith('plant.')}).validate()


_D = LumpedDisturbance()

#: the plant block's rows (eha_common.blocks)
PLANT_PARAMS = COMMON_PARAMS + PLANT_MODEL_PARAMS + (
    ParamSpec('rk4_substeps', 50, 'RK4 steps per control period (h = Ts / rk4_substeps).',
              min=1, max=10000, read_only=True),
    ParamSpec('duration', 30.0, 'Run length [s] of sim time; the node exits 0 at the end. '
              '0 runs until shut down.', min=0.0, max=1e6, read_only=True),
    ParamSpec('initial.z', 0.0, 'Initial piston position z(0) [m] (the scenarios use z_d(0)).',
              min=-10.0, max=10.0, read_only=True),
    ParamSpec('disturbance.enabled', True, 'Apply the lumped disturbances sigma1 and q_Le.'),
    ParamSpec('disturbance.friction_amp', _D.friction_amp,
              'Smoothed Coulomb friction amplitude in sigma1 [N].', min=0.0, max=1e6),
    ParamSpec('disturbance.friction_vel', _D.friction_vel,
              'Velocity scale of the tanh friction [m/s].', min=1e-9, max=10.0),
    ParamSpec('disturbance.load_amp', _D.load_amp, 'Sinusoidal load amplitude in sigma1 [N].',
              min=0.0, max=1e6),
    ParamSpec('disturbance.leak_amp', _D.leak_amp, 'Amplitude of the flow disturbance q_Le '
              '[m^3/s].', min=0.0, max=1e-3),
    ParamSpec('disturbance.omega', _D.omega, 'Angular frequency of load and q_Le [rad/s].',
              min=0.0, max=1e4),
    ParamSpec('fault.cf0', 3.5e-11, 'Leakage fault coefficient Cf0 [m^3/(s Pa^0.5)] (eq. 6).',
              min=0.0, max=1e-5),
    ParamSpec('fault.alpha', 10.0, 'Fault evolution rate alpha [1/s] (eq. 6).',
              min=1e-6, max=1e6),
    ParamSpec('fault.t0', -1.0, 'Scheduled fault onset T0 [s] of sim time; negative: none '
              '(use the inject_fault service instead).', min=-1.0, max=1e6),
    *fault_rows(),
    ParamSpec('seed', 0, 'Seed of the one random generator of every random plant stage '
              '(sensor noise and the like; the canonical ideal scenarios draw nothing).',
              min=0, max=2 ** 31 - 1, read_only=True),
    ParamSpec('valve.u_max', 10.0, 'Valve input range [V]: the plant clamps u to +-u_max (a '
              'real servo valve saturates) and counts and reports every clamp.',
              min=1e-3, max=1e3),
    ParamSpec('lockstep.recorder_timeout', 60.0, 'Lockstep: wall-clock seconds the plant waits '
              'for a lagging recorder (it never runs more than the recorder window ahead of '
              'the recorder\'s acknowledged step) before stopping with an error.',
              min=0.01, max=3600.0),
    ParamSpec('lockstep.wait_for_recorder', False, 'Lockstep: never run more than the '
              'recorder window ahead of the step the recorder acknowledged on '
              '/eha/recorder/progress, and wait for it at the end (set when recording).',
              read_only=True),
    ParamSpec('lockstep.max_speed', 0.0, 'Lockstep: at most this many times real time (the '
              'plant holds each sample until its time at that speed, like a simulator\'s '
              'real-time factor; 0: as fast as the nodes go). The samples are the same at any '
              'speed; a change applies from the next sample.', min=0.0,
              max=1e6),
    ParamSpec('lockstep.command_timeout', 5.0, 'Lockstep: wall-clock seconds to wait for the '
              'command of a step before stopping with an error.', min=0.01, max=3600.0),
    ParamSpec('startup.settle', 0.5, 'Wall-clock seconds to wait after the graph is complete, '
              'so every publisher has matched every subscriber.', min=0.0, max=60.0),
    ParamSpec('realtime.watchdog_periods', 2, 'Realtime: a command older than this many '
              'periods is stale and the valve is set to 0.', min=1, max=100000),
    ParamSpec('realtime.max_catchup', 5, 'Realtime: periods the schedule may fall behind and '
              'catch up; further behind, it restarts from now.', min=0, max=1000),
    ParamSpec('publish_clock', True, 'Lockstep: publish /clock (sim time).'),
    ParamSpec('clock_divider', 10, 'Lockstep: publish /clock every this many samples (10: '
              '100 Hz sim clock at Ts = 1 ms; the nodes stamp and match samples by '
              'header.stamp, /clock only drives their timers and logs).', min=1, max=100000,
              read_only=True),
)

#: realistic sensing and actuation (eha_plant.realism): every default is "off" (the
#: canonical ideal profile); the realistic profile's values are in eha_bringup.system
REALISM_PARAMS = (
    ParamSpec('realism.z_quantum', 0.0, 'Position encoder resolution [m] (measured z is '
              'rounded to it); 0: none.', min=0.0, max=1e-2, read_only=True),
    ParamSpec('realism.z_noise', 0.0, 'Position sensor noise, standard deviation [m], added '
              'before quantisation; 0: none.', min=0.0, max=1e-2, read_only=True),
    ParamSpec('realism.v_from_z', False, 'Measured velocity = backward difference of the '
              'measured position (low-passed at realism.v_cutoff); false: the true v.',
              read_only=True),
    ParamSpec('realism.v_cutoff', 0.0, 'Cut-off [Hz] of the exact first-order low-pass on '
              'the differenced velocity; 0: none.', min=0.0, max=1e5, read_only=True),
    ParamSpec('realism.p_sensors', 0, 'Force sensing F = A P_L: 0 true F, 1 one differential '
              'P_L sensor, 2 two chamber sensors (P1 - P2).', min=0, max=2, read_only=True),
    ParamSpec('realism.p_noise', 0.0, 'Pressure sensor noise, standard deviation [Pa] per '
              'sensor.', min=0.0, max=1e8, read_only=True),
    ParamSpec('realism.p_quantum', 0.0, 'Pressure sensor resolution [Pa] (ADC step); 0: none.',
              min=0.0, max=1e8, read_only=True),
    ParamSpec('realism.valve_order', 0, 'Servo-valve spool dynamics: 0 none, 1 first order, '
              '2 second order (exact over the control period).', min=0, max=2, read_only=True),
    ParamSpec('realism.valve_bandwidth', 100.0, 'Servo-valve bandwidth [Hz] (first order: '
              '-3 dB; second order: natural frequency).', min=1e-3, max=1e5, read_only=True),
    ParamSpec('realism.valve_damping', 0.7, 'Servo-valve damping ratio (second order).',
              min=1e-3, max=10.0, read_only=True),
    ParamSpec('realism.valve_gain', 1.0, 'True valve flow gain / nominal ks (tolerance).',
              min=1e-3, max=1e3, read_only=True),
    # the bench profile's elements (eha_bringup.system BENCH, sources in docs/bench.md)
    ParamSpec('realism.compute_delay', False, 'One control period of computation delay: the '
              'command computed from sample k is applied over [t_k+1, t_k+2] (0 V over the '
              'first period).', read_only=True),
    ParamSpec('realism.dac_quantum', 0.0, 'DAC resolution [V]: the applied u is rounded to '
              'it (12 bit over +-10 V: 20/4096); 0: none.', min=0.0, max=1.0, read_only=True),
    ParamSpec('realism.valve_null_bias', 0.0, 'Servo-valve null bias [V of input]: the flow '
              'is zero at u = -bias.', min=-10.0, max=10.0, read_only=True),
    ParamSpec('realism.valve_hysteresis', 0.0, 'Servo-valve hysteresis [V of input], the '
              'width of a play (backlash) operator on u; 0: none.', min=0.0, max=10.0,
              read_only=True),
    ParamSpec('realism.valve_deadband', 0.0, 'Servo-valve overlap as an input dead zone, '
              'half-width [V]; 0: none.', min=0.0, max=10.0, read_only=True),
    *(spec for i, name in ((1, 'P1, or the P_L sensor'), (2, 'P2')) for spec in (
        ParamSpec(f'realism.p{i}_gain', 1.0, f'Gain error of pressure sensor {i} ({name}): '
                  'reading = gain p + offset + noise.', min=0.5, max=2.0, read_only=True),
        ParamSpec(f'realism.p{i}_offset', 0.0, f'Offset [Pa] of pressure sensor {i}.',
                  min=-1e7, max=1e7, read_only=True))),
    ParamSpec('realism.friction_coulomb', 0.0, 'Seal friction: Coulomb level Fc [N] '
              '(inside the integrator, tanh-regularised); 0: none.', min=0.0, max=1e5,
              read_only=True),
    ParamSpec('realism.friction_stribeck', 0.0, 'Seal friction: static minus Coulomb, Fs '
              '[N], decaying as exp(-(v/vs)^2).', min=0.0, max=1e5, read_only=True),
    ParamSpec('realism.stribeck_velocity', 0.01, 'Seal friction: Stribeck velocity vs '
              '[m/s].', min=1e-6, max=10.0, read_only=True),
    ParamSpec('realism.friction_viscous', 0.0, 'Seal friction: viscous coefficient [N s/m] '
              'beyond the model\'s kb.', min=0.0, max=1e6, read_only=True),
    ParamSpec('realism.friction_velocity', 1e-3, 'Seal friction: tanh regularisation '
              'velocity [m/s] (the sign of v is tanh(v / it)).', min=1e-6, max=1.0,
              read_only=True),
    ParamSpec('realism.load_force', 0.0, 'External load: constant force F0 [N] against '
              'extension (load = -(F0 + kl z)).', min=-1e6, max=1e6, read_only=True),
    ParamSpec('realism.load_stiffness', 0.0, 'External load: spring rate kl [N/m] from '
              'z = 0.', min=0.0, max=1e9, read_only=True),
    ParamSpec('realism.stroke_min', 0.0, 'Retracted end stop [m] (end stops act when '
              'realism.stroke_max > realism.stroke_min).', min=-10.0, max=10.0,
              read_only=True),
    ParamSpec('realism.stroke_max', 0.0, 'Extended end stop [m]; <= stroke_min: no end '
              'stops.', min=-10.0, max=10.0, read_only=True),
    ParamSpec('realism.stop_stiffness', 1e8, 'End-stop contact stiffness [N/m].', min=1.0,
              max=1e12, read_only=True),
    ParamSpec('realism.stop_damping', 2e4, 'End-stop contact damping [N s/m] (the contact '
              'only pushes).', min=0.0, max=1e9, read_only=True),
)

PLANT_PARAMS = PLANT_PARAMS + REALISM_PARAMS
