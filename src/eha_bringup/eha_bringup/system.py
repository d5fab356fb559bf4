"""The system's parameters as data (no ROS imports), derived from the block table.

One source for the in-process engine, the bringup (``eha run``), the launch file and the
committed YAML files in ``eha_bringup/config`` (regenerated with
``python -m eha_bringup.system --write``, checked by a test):

- ``plant.yaml``: the control period and the physical parameters (``/**``: every block has
  the plant model: the plant simulates with it, the others use it as their nominal model);
- ``gains.yaml``: each gain under the one block that owns it (eha_controller.gain_params);
- ``scenario_<trajectory>_<case>.yaml``: the plant's scenario settings and the trajectory.

:func:`resolve` merges such sections for one block exactly as rclpy does for a node
(``/**`` first, then the node's own section, later files win; rows the block does not
declare are ignored), so the engine and the nodes get the same values.
"""

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from ament_index_python.packages import get_package_share_directory
from eha_controller.gain_params import OWNER
from eha_controller.gains import ControllerGains
from eha_controller.trajectory import make_trajectory
from eha_observers.monitor_rows import calibrated_rows
from eha_plant.disturbance import LumpedDisturbance
from eha_plant.parameters import PlantParameters

from eha_bringup.scenarios import CASES, TRAJECTORIES, Scenario, get_scenario
from eha_common import blocks, yaml_doc

#: parameter files every node gets, in order (later files override earlier ones)
COMMON_FILES = ('plant.yaml', 'gains.yaml')
ALL = '/**'

#: one node's parameters, {row: value}
Section = dict[str, Any]
#: {node name or ALL: Section}, the layout of a parameter file's sections
Sections = dict[str, Section]


def scenario_file(trajectory: str, case: str) -> str:
    return f'scenario_{trajectory}_{case}.yaml'


def plant_sections(params: PlantParameters | None = None, ts: float = 0.001) -> Sections:
    p = params or PlantParameters()
    return {ALL: {'control_period': float(ts),
                  **{f'plant.{f.name}': getattr(p, f.name) for f in dataclasses.fields(p)}}}


def gains_sections(gains: ControllerGains | None = None) -> Sections:
    g = gains or ControllerGains()
    out: Sections = {}
    for f in dataclasses.fields(g):
        out.setdefault(OWNER[f.name], {})[f'gains.{f.name}'] = getattr(g, f.name)
    return {b.name: out[b.name] for b in blocks.BLOCKS if b.name in out}


def scenario_sections(scenario: Scenario) -> Sections:
    sc = scenario
    d = sc.disturbance if sc.disturbance is not None else LumpedDisturbance(enabled=False)
    fault = sc.fault
    plant = {
        'duration': float(sc.duration),
        'rk4_substeps': int(sc.substeps),
        'initial.z': float(make_trajectory(sc.trajectory)(0.0).z_d),
        **{f'disturbance.{f.name}': getattr(d, f.name) for f in dataclasses.fields(d)},
        **({'fault.t0': float(fault.t0), 'fault.alpha': float(fault.alpha),
            'fault.cf0': float(fault.cf0)} if fault is not None else {'fault.t0': -1.0}),
        **dict(sc.staged),
    }
    return {ALL: {'control_period': float(sc.Ts)}, 'plant': plant,
            'position_loop': {'trajectory': sc.trajectory}}


def run_sections(controller: str, mode: str = 'lockstep') -> Sections:
    return {ALL: {'controller': controller, 'mode': mode}}


def run_overrides(controller: str, mode: str, *, duration: float, record: bool,
                  bag_path: str | Path | None = None, run_info: Mapping[str, str] | None = None,
                  overrides: Mapping[str, Any] | None = None,
                  plant_overrides: Mapping[str, Any] | None = None,
                  spool_dir: str | Path | None = None) -> Sections:
    """The sections a run adds to the committed files: timing mode and controller for every
    node, the start barrier's extra reader (the recorder), use_sim_time in lockstep, the
    plant's duration and its waiting for the recorder, the recorder's bag and run labels.

    ``overrides``: {name: value} for every node (``/**``); an entry whose value is a dict
    is a whole section {name: value} for the node it names (``/**`` or a block), e.g. the
    sections of :func:`profile_sections` or :func:`eha_bringup.gainsets.sections`.

    ``spool_dir`` (recording, processes layout): every node spools what it publishes there
    and the recorder merges the files (eha_common.spool): no node waits for the recorder."""
    overrides = dict(overrides or {})
    nested = {k: v for k, v in overrides.items() if isinstance(v, dict)}
    flat = {k: v for k, v in overrides.items() if not isinstance(v, dict)}
    sections = {ALL: {**dict(nested.pop(ALL, {})), **flat, 'mode': mode,
                      'controller': controller,
                      'startup.extra_subscribers': 1 if record else 0},
                'plant': {**dict(nested.pop('plant', {})), 'duration': float(duration),
                          'lockstep.wait_for_recorder': bool(record) and mode == 'lockstep',
                          **dict(plant_overrides or {})}}
    for key, section in nested.items():
        sections.setdefault(key, {}).update(section)
    if record and spool_dir:
        sections[ALL].update({'record.spool_dir': str(spool_dir),
                              'startup.extra_subscribers': 0})
        sections['plant']['lockstep.wait_for_recorder'] = False
    if mode == 'lockstep':
        for b in (*blocks.BLOCKS, blocks.RECORDER):
            if b.sim_time:
                sections.setdefault(b.name, {})['use_sim_time'] = True
    if record:
        sections.setdefault('recorder', {}).update(
            bag_path=str(bag_path or ''), run_info=json.dumps(run_info or {}))
    return sections


#: scenario profiles (``eha sim/run --profile``): ``ideal`` adds nothing (the canonical runs)
PROFILES = ('ideal', 'realistic', 'bench')

#: the gain set (gainsets: config/gains_NAME.yaml) every command uses without ``--gains``, per
#: profile: the one ``eha tune``'s shared procedure tuned for that profile, so that the
#: default comparison is fair (issue 19); a profile whose file is not shipped falls back to
#: FALLBACK_GAINS. The Section 4.1 set as printed stays available as ``--gains printed``.
DEFAULT_GAINS = {'ideal': 'tuned', 'realistic': 'tuned', 'bench': 'tuned_bench'}
FALLBACK_GAINS = 'tuned'

#: the realistic profile's sensing and actuation (plant rows ``realism.*``; sources in
#: docs/paper-mapping.md section 7)
REALISTIC = {
    'realism.z_quantum': 1e-6,       # 1 um encoder resolution (e.g. Renishaw RGH24, 1 um)
    'realism.z_noise': 0.5e-6,       # sub-LSB electrical / vibration noise, std
    'realism.v_from_z': True,        # no velocity sensor: differenced encoder
    'realism.v_cutoff': 200.0,       # [Hz] first-order low-pass on the difference
    'realism.p_sensors': 2,          # two chamber transducers, F = A (P1 - P2)
    'realism.p_noise': 12.5e3,       # [Pa] 0.05 % of a 250 bar (25 MPa) range, std
    'realism.p_quantum': 25e6 / 2 ** 16,   # 16-bit ADC over 25 MPa: 381 Pa
    'realism.valve_order': 2,        # servo valve, 2nd order
    'realism.valve_bandwidth': 100.0,  # [Hz] -90 deg point (Moog G761 class)
    'realism.valve_damping': 0.7,
    'realism.valve_gain': 0.9,       # rated-flow tolerance +-10 % (Moog G761 class)
}

#: nominal / true factors of the controllers' and observers' plant model (realistic):
#: the set amounts, and the ranges a random draw (``random_mismatch``) takes them from
MISMATCH = {'beta_e': 0.8, 'Vc': 1.1, 'ks': 1.0, 'kb': 0.5, 'm': 1.2, 'C0': 2.0}
MISMATCH_RANGE = {'beta_e': (0.7, 1.3), 'Vc': (0.9, 1.1), 'ks': (1.0, 1.0), 'kb': (0.5, 1.5),
                  'm': (0.8, 1.2), 'C0': (0.5, 2.0)}
VALVE_GAIN_RANGE = (0.9, 1.1)

#: the bench profile: ``realistic`` plus a physical test bench of Table 1's size (plant rows
#: ``realism.*``; every magnitude's source in docs/bench.md). A = 4e-4 m^2, Ps = 16 MPa:
#: capacity A Ps = 6.4 kN; the pressure sensors' full scale 25 MPa (as REALISTIC).
_P_FS = 25e6
BENCH = {
    **REALISTIC,
    'realism.p_noise': 0.002 * _P_FS,        # 0.2 % FS noise, std (50 kPa)
    'realism.p1_offset': 0.001 * _P_FS,      # offsets within +-0.25 % FS accuracy
    'realism.p2_offset': -0.0008 * _P_FS,
    'realism.p1_gain': 1.003,                # span (gain) error within +-0.5 %
    'realism.p2_gain': 0.998,
    'realism.compute_delay': True,           # sensed at k, applied at k+1
    'realism.dac_quantum': 20.0 / 2 ** 12,   # 12-bit DAC over +-10 V: 4.9 mV
    'realism.valve_null_bias': 0.05,         # [V] 0.5 % of rated input (residual null)
    'realism.valve_hysteresis': 0.05,        # [V] 0.5 % of rated (servo valve < 3 %)
    'realism.valve_deadband': 0.02,          # [V] 0.2 % overlap / threshold (< 0.5 %)
    'realism.friction_coulomb': 100.0,       # [N] seal Coulomb friction
    'realism.friction_stribeck': 50.0,       # [N] static 150 N
    'realism.stribeck_velocity': 0.01,       # [m/s]
    'realism.friction_viscous': 300.0,       # [N s/m] beyond the model's kb = 450
    'realism.friction_velocity': 1e-3,       # [m/s] tanh regularisation
    'realism.load_force': 640.0,             # [N] 10 % of A Ps (e.g. a weight)
    'realism.load_stiffness': 4000.0,        # [N/m]: 1.84 kN (29 % of A Ps) at 300 mm
    'realism.stroke_min': -0.02,             # [m] end stops: a 340 mm stroke that holds
    'realism.stroke_max': 0.32,              #     vfs (-10..21 mm), ramp (0..300 mm)
    'realism.stop_stiffness': 1e8,           # [N/m] steel stop through the rod
    'realism.stop_damping': 2e4,             # [N s/m]
}

#: the tolerance ranges a random bench draw (``profile_sections(..., random_mismatch=True)``)
#: takes its magnitudes from: (low, high) of the value itself, uniform
BENCH_RANGE = {
    'realism.p1_offset': (-0.0025 * _P_FS, 0.0025 * _P_FS),
    'realism.p2_offset': (-0.0025 * _P_FS, 0.0025 * _P_FS),
    'realism.p1_gain': (0.995, 1.005),
    'realism.p2_gain': (0.995, 1.005),
    'realism.valve_null_bias': (-0.1, 0.1),
    'realism.valve_hysteresis': (0.02, 0.1),
    'realism.valve_deadband': (0.0, 0.05),
    'realism.friction_coulomb': (70.0, 130.0),
    'realism.friction_stribeck': (25.0, 75.0),
    'realism.stribeck_velocity': (0.005, 0.02),
    'realism.friction_viscous': (200.0, 400.0),
    'realism.load_force': (512.0, 768.0),
    'realism.load_stiffness': (3200.0, 4800.0),
}


def profile_sections(profile: str = 'ideal', seed: int = 0, random_mismatch: bool = False,
                     params: PlantParameters | None = None,
                     mismatch: Mapping[str, float] | None = None,
                     compute_delay: bool = False) -> Sections:
    """The sections a profile adds (applied after the scenario's): every profile the fault
    monitor's thresholds calibrated for it (config/monitor.yaml, :func:`monitor_sections`);
    ``realistic`` also the plant's ``realism.*`` rows and ``seed`` (its noise) and, for every
    downstream block, a nominal ``plant.*`` model that differs from the plant's (which keeps
    the true values): by the set ``MISMATCH`` factors, or, with ``random_mismatch``, by
    factors drawn from ``MISMATCH_RANGE`` (C0 log-uniform) and a valve gain drawn from
    ``VALVE_GAIN_RANGE``, with a generator seeded by ``seed`` (not the plant's: that one
    draws the noise). ``mismatch`` overrides the factors (e.g. all 1.0: no mismatch).
    ``bench``: ``realistic`` with the ``BENCH`` rows; with ``random_mismatch`` its
    magnitudes too are drawn, from ``BENCH_RANGE`` (a third generator, seeded by
    [seed, 10], so the realistic draws stay those of ``realistic``).
    ``compute_delay``: one period of computation delay in any profile (``bench`` has it)."""
    if profile not in PROFILES:
        raise ValueError(f'unknown profile {profile!r} (choose from {PROFILES})')
    monitor = monitor_sections(profile)
    if profile == 'ideal':
        out = {key: dict(section) for key, section in monitor.items()}
        if compute_delay:
            out['plant'] = {'realism.compute_delay': True}
        return out
    p = params or PlantParameters()
    plant = {**(BENCH if profile == 'bench' else REALISTIC), 'seed': int(seed)}
    if compute_delay:
        plant['realism.compute_delay'] = True
    factors = dict(MISMATCH)
    if random_mismatch:
        rng = np.random.default_rng([int(seed), 9])
        for name, (lo, hi) in MISMATCH_RANGE.items():
            if name == 'C0':
                factors[name] = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
            else:
                factors[name] = float(rng.uniform(lo, hi))
        plant['realism.valve_gain'] = float(rng.uniform(*VALVE_GAIN_RANGE))
        if profile == 'bench':
            rng_b = np.random.default_rng([int(seed), 10])
            for name, (lo, hi) in BENCH_RANGE.items():
                plant[name] = float(rng_b.uniform(lo, hi))
    factors.update(mismatch or {})
    nominal = {f'plant.{name}': float(getattr(p, name) * f) for name, f in factors.items()}
    out = {'plant': plant}
    for b in blocks.DOWNSTREAM:
        out[b.name] = dict(nominal)
    for key, section in monitor.items():
        out[key].update(section)
    # the monitor's velocity model: the profile's encoder-differenced velocity filter
    out.setdefault('fault_monitor', {})['monitor.v_cutoff'] = (
        float(plant['realism.v_cutoff']) if plant.get('realism.v_from_z') else 0.0)
    return out


#: the fault monitor's calibrated thresholds, keyed by profile (eha detect --calibrate)
MONITOR_FILE = 'monitor.yaml'


def monitor_file() -> Path:
    return config_dir() / MONITOR_FILE


def monitor_calibration(profile: str, path: str | Path | None = None) -> dict[str, Any] | None:
    """The record of ``profile`` in config/monitor.yaml (thresholds, seeds, quantile,
    margin), or None."""
    path = Path(path) if path else monitor_file()
    if not path.is_file():
        return None
    data = yaml_doc.read(path) or {}
    return data.get(profile)


def monitor_sections(profile: str) -> Sections:
    """{'fault_monitor': {row: threshold}} of ``profile``'s calibration (docs/faults.md
    section 3: pooled and per controller), or {} for a profile not calibrated."""
    rec = monitor_calibration(profile)
    return {'fault_monitor': calibrated_rows(rec['thresholds'], rec.get(
        'by_controller', {}))} if rec else {}


def resolve(block: blocks.Block, *section_sets: Mapping[str, Mapping[str, Any]]) -> Section:
    """{name: value} of every row ``block`` declares: its defaults, then each set's ``/**``
    and ``block.name`` sections in order."""
    specs = block.param_specs()
    values = {s.name: s.default for s in specs}
    for sections in section_sets:
        for key in (ALL, block.name):
            for name, value in sections.get(key, {}).items():
                if name in values:
                    spec = next(s for s in specs if s.name == name)
                    if isinstance(spec.default, float) and isinstance(value, int) \
                            and not isinstance(value, bool):
                        value = float(value)
                    values[name] = value
    return values


def _nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """{'a.b': 1} -> {'a': {'b': 1}} (the YAML layout ros2 param dump writes)."""
    out: dict[str, Any] = {}
    for name, value in flat.items():
        node = out
        *path, leaf = name.split('.')
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


def to_yaml(sections: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    return {key: {'ros__parameters': _nest(flat)} for key, flat in sections.items()}


def all_files() -> dict[str, str]:
    """{file name: YAML text} of every committed parameter file."""
    files = {'plant.yaml': to_yaml(plant_sections()), 'gains.yaml': to_yaml(gains_sections())}
    for tr in TRAJECTORIES:
        for case in CASES:
            files[scenario_file(tr, case)] = to_yaml(scenario_sections(get_scenario(tr, case)))
    header = ('# Generated by `python -m eha_bringup.system --write`; '
              'edit the core, not this file.\n')
    return {name: header + yaml.safe_dump(data, sort_keys=False) for name, data in files.items()}


def config_dir() -> Path:
    """The installed config directory (falls back to the source tree)."""
    try:
        return Path(get_package_share_directory('eha_bringup')) / 'config'
    except Exception:  # noqa: BLE001 - not installed: use the source tree
        return Path(__file__).resolve().parents[1] / 'config'


#: the Fast DDS profile of every process of a run, in config_dir() (see the file)
DDS_PROFILE = 'fastdds.xml'


def dds_environment() -> dict[str, str]:
    """{variable: value}: what every process of a run gets from the bringup and the launch
    file (each one only where you have not set it), and what to export for ``ros2 run``:
    synchronous publication (about 40 % less CPU per delivery, ``bench/bench_delivery.py``
    rows (a), (b)) and the project's Fast DDS profile (``config/fastdds.xml``)."""
    return {'RMW_FASTRTPS_PUBLICATION_MODE': 'SYNCHRONOUS',
            'FASTRTPS_DEFAULT_PROFILES_FILE': str(Path(config_dir()) / DDS_PROFILE)}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--write', action='store_true', help='write the files into src config/')
    args = ap.parse_args(argv)
    out = Path(__file__).resolve().parents[1] / 'config'
    for name, text in all_files().items():
        if args.write:
            (out / name).write_text(text)
        else:
            print(f'--- {name}\n{text}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
