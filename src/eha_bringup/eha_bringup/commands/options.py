"""The scenario, profile and gain options ``eha sim`` and ``eha run`` share (``eha compare``,
``sweep``, ``tolerance``, ``detect`` and ``report`` use them too), and their checks: each
raises :class:`~eha_bringup.commands.UsageError` for bad input.

Its own module so that neither command imports the other (``eha sim`` does not load what only
``eha run`` needs).
"""

import argparse
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from eha_controller.gains import ControllerGains

from eha_bringup import gainsets, system
from eha_bringup.commands import UsageError
from eha_common import blocks, registry


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    """--controller, --trajectory, --case with the registry's choices."""
    p.add_argument('--controller', default=registry.DEFAULT_CONTROLLER,
                   choices=registry.controller_names())
    p.add_argument('--trajectory', default=registry.DEFAULT_TRAJECTORY,
                   choices=registry.TRAJECTORIES)
    p.add_argument('--case', default=registry.DEFAULT_CASE, choices=registry.CASE_NAMES)
    p.add_argument('--fault-severity', type=float, default=1.0, metavar='X',
                   help="factor on the case's fault magnitudes (docs/faults.md; 0: the "
                        'fault-free twin of the same run, default 1)')


def add_profile_arguments(parser: argparse.ArgumentParser) -> None:
    """--profile, --seed, --gains (eha sim, eha run)."""
    parser.add_argument('--profile', default='ideal', choices=system.PROFILES,
                        help='ideal (canonical, default), realistic (sensor noise and '
                             'quantisation, servo-valve dynamics, model mismatch) or bench '
                             '(realistic plus a physical test bench: seal friction, load, '
                             'end stops, computation delay, valve nonlinearity, DAC, '
                             'pressure-sensor errors; docs/bench.md)')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the realistic profile\'s noise (default 0)')
    parser.add_argument('--compute-delay', action='store_true',
                        help='one control period of computation delay (sensed at k, applied '
                             'at k+1) in any profile (bench has it)')
    parser.add_argument('--gains', default=None, metavar='NAME|FILE',
                        help='gain set or gain file (eha tune); default: the set tuned for '
                             'the profile (tuned; bench: tuned_bench), printed: the Section '
                             '4.1 gains; --set wins')


def fault_severity_rows(case: str, severity: float) -> dict[str, float]:
    """The plant rows that put ``case``'s fault at ``severity`` over the case's scenario file
    (0: the fault unscheduled); UsageError for a bad severity."""
    try:
        rows = registry.fault_rows(case, severity)
    except ValueError as exc:
        raise UsageError(f'--fault-severity: {exc}') from None
    fault = registry.CASES[case].fault
    if not rows and fault is not None:
        rows = {registry.fault_type(fault).param('t0'): -1.0}
    return rows


def check_duration(value: float | None, option: str = '--duration') -> None:
    """UsageError unless ``value`` is a positive duration the plant's ``duration`` row
    accepts (eha_common.blocks.PLANT), so that nothing is started with one it refuses."""
    if value is None:
        return
    if not (math.isfinite(value) and value > 0):
        raise UsageError(f'{option} must be a positive number of seconds, got {value}')
    spec = next(s for s in blocks.PLANT.param_specs() if s.name == 'duration')
    reason = spec.check(float(value))
    if reason:
        raise UsageError(f'{option}: {reason}')


def profile_sections(profile: str, seed: int, compute_delay: bool = False) -> dict[str, Any]:
    """system.profile_sections of ``--profile``/``--seed``/``--compute-delay``; UsageError
    for a seed outside 0..2^31-1."""
    if not 0 <= seed <= 2 ** 31 - 1:
        raise UsageError(f'--seed must be in 0..2^31-1, got {seed}')
    return system.profile_sections(profile, seed, compute_delay=compute_delay)


def resolve_gains(args: argparse.Namespace) -> str:
    """``args.gains`` resolved: as given, or the set tuned for ``args.profile`` (gainsets);
    UsageError for a gain file that does not load."""
    name = gainsets.resolve(args.gains, args.profile)
    try:
        gainsets.read(name)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return str(name)           # argparse gives a str, the default set is named by one


def load_gains(gains_file: str | Path | None, controller: str,
               pairs: Iterable[str] = ()) -> ControllerGains:
    """ControllerGains of a controller: a gain file (or the defaults), then --set."""
    try:
        return gainsets.load(gains_file, controller).with_overrides(pairs)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
