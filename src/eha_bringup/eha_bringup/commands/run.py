"""Run one scenario through the five ROS 2 nodes (separate processes) and record it.

Example: eha run --controller proposed --trajectory vfs --case case2 --mode lockstep
"""

import math

import yaml
from eha_controller.gains import split_assignment

from eha_bringup.commands import UsageError
from eha_bringup.scenarios import CASES, TRAJECTORIES

CONTROLLER_CHOICES = ('proposed', 'bsmcdo', 'dbc')


def add_arguments(p):
    p.add_argument('--controller', default='proposed', choices=CONTROLLER_CHOICES)
    p.add_argument('--trajectory', default='vfs', choices=TRAJECTORIES)
    p.add_argument('--case', default='case1', choices=CASES)
    p.add_argument('--mode', default='lockstep', choices=('lockstep', 'realtime'))
    p.add_argument('--duration', type=float, help='sim seconds (default: the scenario\'s 30 s)')
    p.add_argument('--no-record', action='store_true', help='do not record a bag')
    p.add_argument('--bag', metavar='NAME', help='bag directory name under --bags-dir')
    p.add_argument('--bags-dir', default='bags', help='where bags go (default: bags/)')
    p.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID (default: a free one)')
    p.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                   help='override a node parameter, e.g. gains.k1=40 (repeatable)')
    p.add_argument('--quiet', action='store_true', help='no progress display')


def known_parameters():
    """{name: ParamSpec} of every node parameter (for checking --set before starting)."""
    from eha_controller.position_loop_node import PARAMS as POS
    from eha_observers.matched_observer_node import PARAMS as MO
    from eha_observers.mismatched_observer_node import PARAMS as MMO
    from eha_plant.plant_node import PARAMS as PLANT
    return {s.name: s for group in (PLANT, MMO, MO, POS) for s in group}


def parse_overrides(pairs):
    specs = known_parameters()
    out = {}
    for pair in pairs:
        try:
            name, text = split_assignment(pair)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        spec = specs.get(name)
        if spec is None:
            raise UsageError(f'unknown parameter {name!r}')
        if spec.read_only or name in ('controller', 'trajectory', 'mode'):
            raise UsageError(f'{name} is set by the scenario or another option, not by --set')
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise UsageError(f'cannot parse the value of {name}: {text!r}') from None
        if isinstance(spec.default, float) and isinstance(value, int) \
                and not isinstance(value, bool):
            value = float(value)
        reason = spec.check(value)
        if reason:
            raise UsageError(reason)
        out[name] = value
    return out


def run(args):
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f'--duration must be a positive number of seconds, got {args.duration}')
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise UsageError(f'--domain-id must be in 0..232, got {args.domain_id}')
    overrides = parse_overrides(args.set)
    from eha_bringup.bringup import run_scenario
    try:
        outcome = run_scenario(args.controller, args.trajectory, args.case, mode=args.mode,
                               duration=args.duration, record=not args.no_record,
                               bag_name=args.bag, bags_dir=args.bags_dir, overrides=overrides,
                               progress=not args.quiet, domain_id=args.domain_id)
    except (FileExistsError, FileNotFoundError, RuntimeError) as exc:
        raise UsageError(str(exc)) from None
    print(f'{args.controller} {args.trajectory} {args.case} ({args.mode}): '
          f'{outcome.sim_time:.3f} s sim in {outcome.wall_time:.1f} s wall, exit codes '
          f'{outcome.exit_codes}')
    if outcome.bag_path is not None:
        print(f'bag: {outcome.bag_path}')
        if outcome.returncode == 0:
            from eha_analysis import scoring
            score, _ = scoring.score_bag(outcome.bag_path)
            print(scoring.markdown([score]))
    print(f'logs: {outcome.log_dir}')
    if outcome.message:
        print(outcome.message)
    return outcome.returncode
