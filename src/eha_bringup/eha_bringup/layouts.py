"""The layouts of a run: which processes it starts and, in two-hosts, on which host, as
plain data derived from the block table (no ROS imports).

- ``composed``: one process (``eha_system``) that holds every node;
- ``processes``: one process per block, the recorder in another;
- ``two-hosts`` (``eha run`` only): the processes of ``processes`` split over two network
  namespaces (eha_bringup.netns), :func:`host_a`'s on host A, the others on host B.

:func:`node_actions_data` is what the launch file starts (``ros2 launch eha_bringup
eha.launch.py``); ``eha run`` starts the same processes (eha_bringup.supervisor).
"""

import os
import tempfile
from typing import TypedDict

import yaml

from eha_bringup import netns, system
from eha_bringup.bagdir import default_bag_name
from eha_common import blocks, registry, yaml_doc

#: the layouts with one process per node: ``processes`` and its processes split over two
#: hosts (``two-hosts``, ``eha run`` only: two network namespaces, eha_bringup.netns)
PER_PROCESS = ('processes', netns.LAYOUT)

#: one process: (package, executable, node name or None for the composed one, arguments)
Process = tuple[str, str, str | None, list[str]]


def host_a() -> tuple[str, ...]:
    """The blocks of host A in the two-hosts layout: the plant and the writers of what it
    reads at step k (the force loop's u_k): the critical path (two hops per step, docs/
    architecture.md section 2) stays on one host, and the link carries only what the
    blocks with a whole period of slack exchange with it (the state, the command, and their
    step k-1 outputs). Every other block and the recorder run on host B."""
    plant = blocks.PLANT
    return (plant.name, *(blocks.writer_of(i.topic).name for i in plant.inputs if i.lag == 0))


def host_of(name: str) -> str:
    """'a' or 'b': where the process ``name`` (a block or 'recorder') runs in two-hosts."""
    return 'a' if name in host_a() else 'b'


def processes(layout: str, record: bool) -> list[Process]:
    """[(package, executable, node name or None, arguments)] of a run's processes, the
    recorder first (composed: one ``eha_system`` that holds every node)."""
    if layout == 'composed':
        return [('eha_bringup', 'eha_system', None, ['--record'] if record else [])]
    if layout not in PER_PROCESS:
        raise ValueError(f'unknown layout {layout!r} (composed, {", ".join(PER_PROCESS)})')
    rec = [blocks.RECORDER] if record else []
    return [(b.package, b.executable, b.name, []) for b in (*rec, *blocks.BLOCKS)]


class NodeAction(TypedDict):
    """One process the launch file starts (parameters: file paths, later ones win)."""

    package: str
    executable: str
    name: str | None
    parameters: list[str]
    arguments: list[str]


def node_actions_data(controller: str, trajectory: str, case: str, mode: str, layout: str,
                      record: bool, bag_path: str = '', duration: float | None = None,
                      config_dir: str | os.PathLike[str] | None = None,
                      overrides_dir: str | None = None) -> list[NodeAction]:
    """What the launch file starts, as plain data: [{package, executable, name, parameters,
    arguments}] (parameters: file paths, later ones win)."""
    if controller not in registry.controller_names():
        raise ValueError(f'unknown controller {controller!r}')
    cfg = config_dir or system.config_dir()
    files = [os.path.join(cfg, f) for f in system.COMMON_FILES]
    files.append(os.path.join(cfg, system.scenario_file(trajectory, case)))
    if duration is None:
        duration = yaml_doc.read(files[-1])['plant']['ros__parameters']['duration']
    if record and not bag_path:
        bag_path = os.path.join('bags', default_bag_name(controller, trajectory, case, mode))
    info = {'controller': controller, 'trajectory': trajectory, 'case': case, 'mode': mode,
            'layout': layout, 'duration': repr(float(duration)), 'recorded_by': 'ros2 launch'}
    sections = system.run_overrides(controller, mode, duration=float(duration), record=record,
                                    bag_path=os.path.abspath(bag_path) if record else None,
                                    run_info=info)
    over = os.path.join(overrides_dir or tempfile.mkdtemp(prefix='eha-launch-'),
                        'overrides.yaml')
    with open(over, 'w') as f:
        yaml.safe_dump(system.to_yaml(sections), f)
    return [{'package': package, 'executable': exe, 'name': name,
             'parameters': [*files, over], 'arguments': args}
            for package, exe, name, args in processes(layout, record)]
