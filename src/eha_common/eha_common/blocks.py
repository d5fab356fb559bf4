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
"""

from dataclasses import dataclass
from typing import Any

from eha_common import topics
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
