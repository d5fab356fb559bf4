"""The block diagram as data: the one table the engine, the nodes, the plant's start-up
barrier, the bringup, the launch file and the CLI are derived from (no ROS imports).

Each :class:`Block` names its core factory, its inputs (topic, and whether it reads the
output of step k or of step k-1), its outputs, the parameter rows it owns, and the
executable and node name of its ROS shell. The data-flow rule (docs/architecture.md
section 2): every block computes its step-k output from the plant's sample k and the other
blocks' outputs of step k-1; only the plant reads a step-k output of another block (the
force loop's u_k, which gates the next sample).

A core (what ``Block.core`` builds as ``factory(values, Ts)`` from the block's parameter
values) provides:

- downstream blocks: ``compute(k, t, state, prev) -> {topic: values}`` with
  ``state = (z, v, F)`` of step k and ``prev = {input name: values of step k-1}``
  (zeros at k = 0), and ``apply(values)`` for an accepted live parameter change;
- the plant: ``sample(k, t) -> {topic: values}`` (its outputs at t_k),
  ``advance(u, Ts)`` (integrate to t_k+1 with u held) and ``apply(values)``.

The 'module:attr' strings here and in eha_common.registry point at packages above this one
(no import of them here: no circle); :func:`check_references` checks every one at start-up
(the ``eha`` command, every node executable) and names the entry of a wrong one.
"""

import ast
import importlib.util
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from eha_common import registry, topics
from eha_common.params import ParamSpec, Values
from eha_common.registry import load


@dataclass(frozen=True)
class Input:
    """``name``: the key in ``prev``; ``lag``: 0 reads step k, 1 reads step k-1."""

    name: str
    topic: str
    lag: int = 1


@dataclass(frozen=True)
class Block:
    name: str                 # node name (and the key of its parameter section in YAML)
    package: str
    executable: str
    core: str                 # 'module:factory' -> core (see the module docstring)
    inputs: tuple[Input, ...]
    outputs: tuple[str, ...]
    params: str               # 'module:ROWS' -> tuple of eha_common.params.ParamSpec
    sim_time: bool = True     # lockstep: follows /clock (the plant publishes it)
    priority: int = 50        # realtime: SCHED_FIFO priority where permitted
    #: lockstep, processes layout: the half of the CPUs the process is pinned to (0: the
    #: plant and the loops that feed its command; 1: the rest; eha_bringup.scheduling)
    cpu_group: int = 1

    def param_specs(self) -> tuple[ParamSpec, ...]:
        return tuple(load(self.params))

    def make_core(self, values: Values, ts: float) -> Any:
        return load(self.core)(values, ts)

    def input(self, name: str) -> Input:
        return next(i for i in self.inputs if i.name == name)

    def warm_up(self, values: Values, ts: float, steps: int = 3) -> None:
        """Run ``steps`` steps of a throwaway core of this block (zero state and inputs), so
        that its first real step does not pay for the first calls (the jitted laws load:
        the force loop's first step took 471 ms cold, the fault monitor's second 12 ms,
        against 0.01 ms warm); the block's own core is untouched. A downstream block only
        (the plant has its own ``warm_up``). A core that fails on the zero sample is left
        cold: its real first step reports what is wrong."""
        core = self.make_core(values, ts)
        prev = {i.name: (0.0,) * len(topics.FIELDS[i.topic]) for i in self.inputs if i.lag}
        try:
            for k in range(steps):
                core.compute(k, k * ts, (0.0, 0.0, 0.0), prev)
        except Exception:  # noqa: BLE001 - see the docstring
            pass


STATE_INPUT = Input('state', topics.STATE, lag=0)

BLOCKS = (
    Block('plant', 'eha_plant', 'plant_node', 'eha_plant.block:PlantCore',
          inputs=(Input('command', topics.COMMAND, lag=0),),
          outputs=(topics.STATE, topics.TRUTH),
          params='eha_plant.model_params:PLANT_PARAMS', sim_time=False, priority=60,
          cpu_group=0),
    Block('mismatched_observer', 'eha_observers', 'mismatched_observer_node',
          'eha_observers.blocks:MismatchedObserverCore',
          inputs=(STATE_INPUT, Input('desired', topics.DESIRED_FORCE)),
          outputs=(topics.SIGMA1,),
          params='eha_observers.blocks:MISMATCHED_PARAMS'),
    Block('matched_observer', 'eha_observers', 'matched_observer_node',
          'eha_observers.blocks:MatchedObserverCore',
          inputs=(STATE_INPUT, Input('command', topics.COMMAND)),
          outputs=(topics.SIGMA2,),
          params='eha_observers.blocks:MATCHED_PARAMS'),
    Block('position_loop', 'eha_controller', 'position_loop_node',
          'eha_controller.blocks:PositionLoopCore',
          inputs=(STATE_INPUT, Input('sigma1', topics.SIGMA1)),
          outputs=(topics.REFERENCE, topics.DESIRED_FORCE),
          params='eha_controller.blocks:POSITION_LOOP_PARAMS', cpu_group=0),
    Block('force_loop', 'eha_controller', 'force_loop_node',
          'eha_controller.blocks:ForceLoopCore',
          inputs=(STATE_INPUT, Input('desired', topics.DESIRED_FORCE),
                  Input('sigma2', topics.SIGMA2)),
          outputs=(topics.COMMAND,),
          params='eha_controller.blocks:FORCE_LOOP_PARAMS', priority=60, cpu_group=0),
    # reads only (docs/faults.md): no other block reads its output
    Block('fault_monitor', 'eha_observers', 'fault_monitor_node',
          'eha_observers.monitor:FaultMonitorCore',
          inputs=(STATE_INPUT, Input('sigma1', topics.SIGMA1), Input('sigma2', topics.SIGMA2),
                  Input('command', topics.COMMAND)),
          outputs=(topics.ALARM,),
          params='eha_observers.monitor:MONITOR_PARAMS', priority=40),
)
BY_NAME = {b.name: b for b in BLOCKS}
PLANT = BY_NAME['plant']
#: the blocks downstream of the plant (the sample-driven nodes), in table order
DOWNSTREAM = tuple(b for b in BLOCKS if b is not PLANT)

#: the recorder: not a block of the control chain, but part of the system. In real time it
#: runs at SCHED_FIFO 45 where permitted: below the chain (50-60), but never starved by
#: normal load, which would leave the chain's writers retransmitting to it (measured: a
#: starved recorder made the plant's DDS thread spin at FIFO 60 and stall the run)
RECORDER = Block('recorder', 'eha_bringup', 'recorder_node', 'eha_bringup.recorder_node:Recorder',
                 inputs=tuple(Input(t.strip('/').replace('/', '_'), t) for t in
                              topics.SAMPLED_TOPICS),
                 outputs=(topics.RECORDER_PROGRESS,), params='eha_bringup.recorder_node:PARAMS',
                 priority=45)


class BadReference(LookupError):
    """A 'module:attr' string of the block table or a registry that does not name what it
    must (the message names the entry, where it is written and the string)."""


#: where the built-in strings are written (their entries' location in the message)
_HOMES = {'blocks': __file__, 'registry': registry.__file__}


def references() -> tuple[tuple[str, str, str], ...]:
    """(entry, 'module:attr', what it must be) of every string of the block table and the
    registries (eha_common.registry: the controllers, the plug-ins included, and the fault
    types), in table order. ``what``: 'callable' or 'rows' (a tuple of ParamSpec)."""
    out = []
    for b in (*BLOCKS, RECORDER):
        where = f'blocks.{"RECORDER" if b is RECORDER else "BLOCKS"}[{b.name!r}]'
        out += [(f'{where}.core', b.core, 'callable'), (f'{where}.params', b.params, 'rows')]
    for c in registry.controllers().values():
        where = (f'registry.BUILTIN_CONTROLLERS[{c.name!r}]' if c in registry.BUILTIN_CONTROLLERS
                 else f'entry point {c.name!r} of {registry.ENTRY_POINT_GROUP}')
        out += [(f'{where}.outer', c.outer, 'callable'), (f'{where}.inner', c.inner, 'callable')]
    out += [(f'registry.FAULT_TYPES[{f.name!r}].profile', f.profile, 'callable')
            for f in registry.FAULT_TYPES.values()]
    return tuple(out)


def _source(module: str, cache: dict[str, str | tuple[str, str]]) -> str | tuple[str, str]:
    """(file, text) of ``module``'s source, found without running it (its packages'
    ``__init__`` do run), or why there is none."""
    if module not in cache:
        try:
            spec = importlib.util.find_spec(module)
        except (ImportError, ValueError) as exc:
            spec, why = None, f'no module {module!r} ({type(exc).__name__}: {exc})'
        else:
            why = f'no module {module!r}'
        if spec is None or not spec.origin or not spec.origin.endswith('.py'):
            cache[module] = why if spec is None else f'{module} is not a Python source file'
        else:
            cache[module] = (spec.origin, Path(spec.origin).read_text())
    return cache[module]


def _bound_names(file: str, text: str) -> set[str]:
    """The names a module's source binds at module level (defs, classes, assignments,
    imports, also inside top-level if / try / with / for)."""
    names: set[str] = set()
    todo: list[ast.stmt] = list(ast.parse(text, file).body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split('.')[0] for a in node.names)
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names.update(n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name))
        elif isinstance(node, (ast.If, ast.Try, ast.With, ast.For)):
            todo += [*node.body, *getattr(node, 'orelse', ()), *getattr(node, 'finalbody', ()),
                     *(st for h in getattr(node, 'handlers', ()) for st in h.body)]
    return names


def _defines(file: str, text: str, name: str) -> bool:
    """Whether the source binds ``name`` at module level: a def, class or assignment at
    column 0 (a regular expression, the common case), else :func:`_bound_names` (ast:
    imports and conditional definitions too; 10x the time)."""
    n = re.escape(name)
    if re.search(rf'^(?:(?:async\s+)?def|class)\s+{n}\b|^{n}\s*[:=](?!=)', text, re.MULTILINE):
        return True
    return name in _bound_names(file, text)


def _problem(path: str, what: str, load_modules: bool,
             cache: dict[str, str | tuple[str, str]]) -> str | None:
    """Why ``path`` does not name a ``what`` (see :func:`references`), or None."""
    module, sep, attr = path.partition(':')
    if not sep or not module or not attr:
        return 'not of the form package.module:attribute'
    source = _source(module, cache)
    if isinstance(source, str):
        return source
    if not _defines(*source, attr.split('.')[0]):
        return f'module {module} defines no {attr.split(".")[0]!r}'
    if not load_modules:
        return None
    try:
        obj = load(path)
    except Exception as exc:  # noqa: BLE001 - reported with the entry that names it
        return f'{type(exc).__name__}: {exc}'
    if what == 'callable' and not callable(obj):
        return f'names a {type(obj).__name__}, not a class or function'
    if what == 'rows' and not (isinstance(obj, tuple)
                               and all(isinstance(r, ParamSpec) for r in obj)):
        return f'names a {type(obj).__name__}, not a tuple of eha_common.params.ParamSpec'
    return None


def _written_at(where: str, path: str) -> str:
    """``file:line`` of the string of a built-in entry (its first occurrence), else ''."""
    home = _HOMES.get(where.split('.')[0])
    if home is None:
        return ''
    for i, line in enumerate(Path(home).read_text().splitlines(), 1):
        if f"'{path}'" in line:
            return f' ({home}:{i})'
    return ''


def check_references(load_modules: bool = False) -> None:
    """Check every 'module:attr' string of the block table and the registries: its module
    exists and defines the attribute (read from the sources, nothing imported: 35-45 ms on
    a 2-core machine at load 16);
    ``load_modules``: also import each and check it names a callable or a tuple of rows.
    Called at the start of the ``eha`` command and of every node executable
    (eha_common.node_process.run), so that a wrong name fails there with its entry, not
    when a core is first built. BadReference naming every bad one."""
    cache: dict[str, str | tuple[str, str]] = {}
    bad = [f'{where} = {path!r}{_written_at(where, path)}: {why}'
           for where, path, what in references()
           if (why := _problem(path, what, load_modules, cache)) is not None]
    if bad:
        raise BadReference('unresolved name' + ('s' if len(bad) > 1 else '') + ' in the '
                           'block table or the registries: ' + '; '.join(bad))


def block(name: str) -> Block:
    if name not in BY_NAME:
        raise KeyError(f'unknown block {name!r} (blocks: {", ".join(BY_NAME)})')
    return BY_NAME[name]


def writer_of(topic: str) -> Block:
    """The one block that publishes ``topic`` (the only legitimate writer)."""
    for b in BLOCKS:
        if topic in b.outputs:
            return b
    raise KeyError(f'no block publishes {topic}')


def readers_of(topic: str) -> tuple[Block, ...]:
    """The blocks that subscribe to ``topic``, in table order."""
    return tuple(b for b in BLOCKS if any(i.topic == topic for i in b.inputs))


def chain_topics() -> tuple[str, ...]:
    """Every topic a block publishes (the control chain plus /eha/reference and truth)."""
    return tuple(t for b in BLOCKS for t in b.outputs)


def _check_table() -> None:
    """The data-flow rule holds for the table (checked at import: a wrong edit fails fast)."""
    for b in BLOCKS:
        for i in b.inputs:
            w = writer_of(i.topic)
            if i.lag == 0 and b is not PLANT and w is not PLANT:
                raise ValueError(f'{b.name} reads {i.topic} of step k; only the plant\'s '
                                 f'outputs may be read at lag 0')
            if i.lag not in (0, 1):
                raise ValueError(f'{b.name}: lag of {i.topic} must be 0 or 1')
        for t in b.outputs:
            if t not in topics.FIELDS and t != topics.RECORDER_PROGRESS:
                raise ValueError(f'{b.name} publishes {t}, which has no layout')
    for t in topics.SAMPLED_TOPICS:
        writer_of(t)


_check_table()
