"""Run one scenario through the ROS 2 nodes of the block table and record it.

Layouts: ``composed`` (default: every node in one process, ``eha_system``; deliveries inside
a process cost about 15 times less) or ``processes`` (one process per node, as ``ros2 run``
starts them). Example: eha run --controller proposed --trajectory vfs --case case2
"""


import math

import yaml
from eha_controller.gains import split_assignment

from eha_bringup.commands import UsageError
from eha_common import registry


def add_scenario_arguments(p):
    """--controller, --trajectory, --case with the registry's choices."""
    p.add_argument('--controller', default=registry.DEFAULT_CONTROLLER,
                   choices=registry.controller_names())
    p.add_argument('--trajectory', default=registry.DEFAULT_TRAJECTORY,
                   choices=registry.TRAJECTORIES)
    p.add_argument('--case', default=registry.DEFAULT_CASE, choices=registry.CASE_NAMES)


def add_system_arguments(p):
    """--mode and --layout (eha run, eha compare)."""
    p.add_argument('--mode', default='lockstep', choices=registry.MODES)
    p.add_argument('--layout', default='composed', choices=registry.LAYOUTS,
                   help='composed: every node in one process (default, cheapest delivery); '
                        'processes: one process per node')


def add_arguments(p):
    add_scenario_arguments(p)
    add_system_arguments(p)
    p.add_argument('--duration', type=float, help='sim seconds (default: the scenario\'s 30 s)')
    p.add_argument('--no-record', action='store_true', help='do not record a bag')
    p.add_argument('--bag', metavar='NAME', help='bag directory name under --bags-dir')
    p.add_argument('--bags-dir', default='bags', help='where bags go (default: bags/)')
    p.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID (default: a free one)')
    p.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                   help='override a node parameter, e.g. gains.k1=40 (repeatable)')
    p.add_argument('--quiet', action='store_true', help='no progress display')


def known_parameters():
    """{name: ParamSpec} of every block's parameter (for checking --set before starting)."""
    from eha_common import blocks
    return {s.name: s for b in blocks.BLOCKS for s in b.param_specs()}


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
                               layout=args.layout,
                               duration=args.duration, record=not args.no_record,
                               bag_name=args.bag, bags_dir=args.bags_dir, overrides=overrides,
                               progress=not args.quiet, domain_id=args.domain_id)
    except (FileExistsError, FileNotFoundError, RuntimeError) as exc:
        raise UsageError(str(exc)) from None
    print(f'{args.controller} {args.trajectory} {args.case} ({args.mode}, {args.layout}): '
          f'{outcome.sim_time:.3f} s sim in {outcome.wall_time:.1f} s wall, exit codes '
          f'{outcome.exit_codes}')
    if outcome.bag_path is not None:
        print(f'bag: {outcome.bag_path}')
        if outcome.returncode == 0:
            from eha_analysis.bag import BagError

            from eha_analysis import scoring
            try:
                score, _ = scoring.score_bag(outcome.bag_path)
            except BagError as exc:
                raise UsageError(f'cannot score {outcome.bag_path}: {exc}') from None
            print(scoring.markdown([score]))
    print(f'logs: {outcome.log_dir}')
    if outcome.message:
        print(outcome.message)
    return outcome.returncode
