"""Run one scenario through the ROS 2 nodes of the block table and record it.

Layouts: ``composed`` (default: every node in one process, ``eha_system``; deliveries inside
a process cost about 15 times less), ``processes`` (one process per node, as ``ros2 run``
starts them) or ``two-hosts`` (root: the processes on two network namespaces joined by a
veth pair, as on two machines; docs/scale.md).
Example: eha run --controller proposed --trajectory vfs --case case2
"""


import argparse
import difflib
import sys
from collections.abc import Iterable, Mapping
from typing import Any

from eha_analysis.bag import BagError
from eha_controller.gains import split_assignment

from eha_analysis import scoring
from eha_bringup import gainsets, netns, system
from eha_bringup.bringup import bag_name_problem, bags_dir_problem, run_scenario
from eha_bringup.commands import UsageError
from eha_bringup.commands.options import (
    add_profile_arguments,
    add_scenario_arguments,
    check_duration,
    fault_severity_rows,
    load_gains,
    profile_sections,
)
from eha_bringup.netns import LAYOUT
from eha_bringup.scheduling import CHOICES
from eha_common import blocks, registry, yaml_doc


def add_system_arguments(p: argparse.ArgumentParser, two_hosts: bool = False) -> None:
    """--mode, --layout and --sched (eha run, eha compare; ``two_hosts``: the layout
    two-hosts too, eha run only)."""
    p.add_argument('--mode', default='lockstep', choices=registry.MODES)
    p.add_argument('--layout', default='composed',
                   choices=(*registry.LAYOUTS, LAYOUT) if two_hosts else registry.LAYOUTS,
                   help='composed: every node in one process (default, cheapest delivery); '
                        'processes: one process per node' +
                        ('; two-hosts (root): the processes split over two network '
                         'namespaces joined by a veth pair, DDS over UDP between them '
                         '(docs/scale.md)' if two_hosts else ''))
    p.add_argument('--sched', default='auto', choices=CHOICES,
                   help='auto (default): real time at SCHED_FIFO where permitted; lockstep '
                        'with the processes layout at SCHED_BATCH, each process pinned to '
                        'one half of the CPUs; normal: the OS defaults')


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_scenario_arguments(p)
    add_system_arguments(p, two_hosts=True)
    p.add_argument('--duration', type=float, help='sim seconds (default: the scenario\'s 30 s)')
    p.add_argument('--no-record', action='store_true', help='do not record a bag')
    p.add_argument('--bag', metavar='NAME', help='bag directory name under --bags-dir')
    p.add_argument('--bags-dir', default='bags', help='where bags go (default: bags/)')
    p.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID (default: a free one)')
    p.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                   help='override a node parameter, e.g. gains.k1=40 (repeatable)')
    p.add_argument('--quiet', action='store_true', help='no progress display')
    add_profile_arguments(p)


def profile_overrides(profile: str, seed: int, gains_file: str | None, controller: str,
                      compute_delay: bool = False) -> dict[str, dict[str, Any]]:
    """The sections ``--profile``/``--seed``/``--gains`` add to a run's overrides (nested:
    system.run_overrides puts each under its node), exactly those the engine applies; no
    ``--gains`` (None): the set tuned for the profile (gainsets.default_name)."""
    out: dict[str, dict[str, Any]] = {}
    name = gainsets.resolve(gains_file, profile)
    for key, section in system.gains_sections(load_gains(name, controller)).items():
        out.setdefault(key, {}).update(section)
    for key, section in profile_sections(profile, seed, compute_delay).items():
        out.setdefault(key, {}).update(section)
    return out


def with_profile(overrides: Mapping[str, Any], args: argparse.Namespace,
                 controller: str) -> dict[str, Any]:
    """A run's overrides: ``--set`` values plus the sections of ``--profile``/``--seed``/
    ``--gains`` (eha run, eha compare). ``--set`` wins over the gain file and the scenario
    file: flat ``/**`` entries are overridden by a node's own section (a gain file's, or the
    scenario's plant section, e.g. ``fault.t0``), so a ``--set`` value is also written into
    the section of every block that declares it."""
    nested = profile_overrides(args.profile, args.seed, args.gains, controller,
                               getattr(args, 'compute_delay', False))
    for name, value in overrides.items():
        for b in blocks.BLOCKS:
            if any(s.name == name for s in b.param_specs()):
                nested.setdefault(b.name, {})[name] = value
    return {**overrides, **nested}


def known_parameters() -> dict[str, Any]:
    """{name: ParamSpec} of every block's parameter (for checking --set before starting)."""
    return {s.name: s for b in blocks.BLOCKS for s in b.param_specs()}


def parse_value(text: str) -> Any:
    """The value of a ``--set`` text: an int or a float for every literal Python's int() or
    float() accepts (``4e1``, ``1e-3``, ``40.0e0``, which YAML would read as strings), else
    YAML (booleans, strings, lists)."""
    for convert in (int, float):
        try:
            return convert(text)
        except ValueError:
            pass
    return yaml_doc.parse(text)


def _coerce(spec: Any, value: Any) -> Any:
    """An integer for a float row becomes a float; a whole float for an integer row an int."""
    if isinstance(spec.default, bool) or isinstance(value, bool):
        return value
    if isinstance(spec.default, float) and isinstance(value, int):
        return float(value)
    if isinstance(spec.default, int) and isinstance(value, float):
        if not value.is_integer():
            raise UsageError(f'{spec.name} must be an integer, got {value}')
        return int(value)
    return value


def parse_overrides(pairs: Iterable[str]) -> dict[str, Any]:
    """{name: value} of ``--set NAME=VALUE`` pairs, each checked against its block's row;
    UsageError for an unknown, read-only or refused one."""
    specs = known_parameters()
    out = {}
    for pair in pairs:
        try:
            name, text = split_assignment(pair)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        spec = specs.get(name)
        if spec is None:
            near = difflib.get_close_matches(name, specs, n=3)
            raise UsageError(f'unknown parameter {name!r}' +
                             (f' (did you mean {", ".join(near)}?)' if near else ''))
        if spec.read_only or name in ('controller', 'trajectory', 'mode'):
            raise UsageError(f'{name} is set by the scenario or another option, not by --set')
        try:
            value = parse_value(text)
        except yaml_doc.Error:
            raise UsageError(f'cannot parse the value of {name}: {text!r}') from None
        value = _coerce(spec, value)
        reason = spec.check(value)
        if reason:
            raise UsageError(reason)
        out[name] = value
    return out


def check_bag_location(bag: str | None, bags_dir: str) -> None:
    """UsageError unless ``--bag`` stays inside ``--bags-dir`` and that can hold it."""
    problem = bag_name_problem(bag) if bag is not None else None
    if problem:
        raise UsageError(f'--bag: {problem}')
    problem = bags_dir_problem(bags_dir)
    if problem:
        raise UsageError(f'--bags-dir {problem}')


def run(args: argparse.Namespace) -> int:
    check_duration(args.duration)
    if args.layout == netns.LAYOUT:
        problem = netns.problem()     # before anything is started or created
        if problem:
            raise UsageError(problem)
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise UsageError(f'--domain-id must be in 0..232, got {args.domain_id}')
    overrides = with_profile(parse_overrides(args.set), args, args.controller)
    if args.fault_severity != 1.0:
        plant = dict(overrides.get('plant', {}))
        plant.update(fault_severity_rows(args.case, args.fault_severity))
        overrides['plant'] = plant
    if not args.no_record:
        check_bag_location(args.bag, args.bags_dir)
    try:
        outcome = run_scenario(args.controller, args.trajectory, args.case, mode=args.mode,
                               layout=args.layout,
                               duration=args.duration, record=not args.no_record,
                               bag_name=args.bag, bags_dir=args.bags_dir, overrides=overrides,
                               progress=not args.quiet, domain_id=args.domain_id,
                               sched=args.sched)
    except (FileExistsError, FileNotFoundError, RuntimeError) as exc:
        raise UsageError(str(exc)) from None
    print(f'{args.controller} {args.trajectory} {args.case} ({args.mode}, {args.layout}): '
          f'{outcome.sim_time:.3f} s sim in {outcome.wall_time:.1f} s wall, exit codes '
          f'{outcome.exit_codes}')
    if outcome.link_stats:
        s = outcome.link_stats
        print(f'link: host A sent {s["tx_bytes"]} bytes in {s["tx_packets"]} packets, '
              f'received {s["rx_bytes"]} bytes in {s["rx_packets"]} packets')
    if outcome.bag_path is not None:
        print(f'bag: {outcome.bag_path}')
        if outcome.returncode == 0:
            try:
                score, _ = scoring.score_bag(outcome.bag_path)
            except BagError as exc:
                raise UsageError(f'cannot score {outcome.bag_path}: {exc}') from None
            print(scoring.markdown([score]))
    print(f'logs: {outcome.log_dir}')
    if outcome.message:
        first, _, rest = outcome.message.partition('\n')
        print(f'eha run: error: {first}' if outcome.returncode not in (0, 130) else first,
              file=sys.stderr)
        if rest:
            print(rest.rstrip('\n'), file=sys.stderr)
    return outcome.returncode
