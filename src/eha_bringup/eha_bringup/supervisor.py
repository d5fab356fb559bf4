"""The running system: the processes of one run in one layout (eha_bringup.layouts), on a
DDS domain of its own (eha_bringup.domain), each with the common and the scenario's
parameter files plus the run's overrides file, scheduled as eha_bringup.scheduling plans,
stopped in order (plant, the other nodes, the recorder last so that it drains and finalises
the bag). :func:`eha_bringup.bringup.run_scenario` drives one :class:`System` for ``eha
run``; the integration tests drive it directly.
"""

import contextlib
import json
import os
import secrets
import subprocess
import tempfile
from collections.abc import Callable, Mapping
from importlib.metadata import version
from pathlib import Path
from typing import Any

import yaml

from eha_bringup import layouts, netns, scheduling, system
from eha_bringup.bagdir import check_bag
from eha_bringup.child import (
    PROCESS_SPECS,
    SYSTEM,
    ChildProcess,
    ExitCode,
    OnStatus,
    node_command,
    stop_processes,
)
from eha_bringup.domain import DomainLease, dds_shm_files, remove_stale_shm
from eha_common import blocks, yaml_doc
from eha_common import topics as node_io

#: called with a process's name and each line it writes (newline included)
OnProcessLine = Callable[[str, str], None]


def software_version() -> str:
    """``<package version>+<git commit>`` of this tree ('unknown' parts where not known)."""
    try:
        v = version('eha_bringup')
    except Exception:  # noqa: BLE001
        v = 'unknown'
    root = Path(__file__).resolve()
    for parent in root.parents:
        if (parent / '.git').exists():
            with contextlib.suppress(OSError, subprocess.SubprocessError):
                sha = subprocess.run(['git', '-C', str(parent), 'rev-parse', '--short', 'HEAD'],
                                     capture_output=True, text=True, timeout=5).stdout.strip()
                if sha:
                    v += f'+{sha}'
            break
    return v


class System:
    """The running system, its own domain, logs in ``log_dir``.

    ``start()`` launches the recorder (if ``bag_path``) and the nodes in the chosen layout;
    ``procs`` maps process names to processes; ``stop()`` shuts everything down in order
    and returns exit codes. ``on_status`` gets every process's structured status
    (eha_common.status), ``on_line`` every line a process writes.
    """

    def __init__(self, controller: str, trajectory: str, case: str, *, mode: str = 'lockstep',
                 layout: str = 'composed', duration: float | None = None,
                 bag_path: str | os.PathLike[str] | None = None,
                 overrides: Mapping[str, Any] | None = None, domain_id: int | None = None,
                 log_dir: str | os.PathLike[str] | None = None,
                 plant_overrides: Mapping[str, Any] | None = None,
                 on_status: OnStatus | None = None, sched: str = 'auto',
                 on_line: OnProcessLine | None = None, spool: bool = True) -> None:
        if layout not in ('composed', *layouts.PER_PROCESS):
            raise ValueError(f'unknown layout {layout!r} (composed, '
                             f'{", ".join(layouts.PER_PROCESS)})')
        if layout == netns.LAYOUT:
            problem = netns.problem()
            if problem:
                raise RuntimeError(problem)
        #: recording with the processes layout: every node spools what it publishes and the
        #: recorder merges the files (eha_common.spool; lossless by construction in both
        #: modes, and eight fewer deliveries between processes per step). Never in
        #: two-hosts: a spool is a local file, and on two real hosts the recorder could not
        #: read host A's; its recorder subscribes to every sampled topic over DDS (host A's
        #: across the link) and, in lockstep, the plant waits for its acknowledgements
        #: (lossless by construction, as in the composed layout; docs/scale.md section 4)
        self.spool = spool and layout == 'processes' and bag_path is not None
        #: two-hosts: the two network namespaces of this run (eha_bringup.netns; made by
        #: start(), removed by stop()) and the byte counts of host A's end of the link
        self.link: netns.Link | None = None
        self.link_stats: dict[str, int] = {}
        #: {process name: scheduling.Sched} (eha_bringup.scheduling)
        self.scheduling = scheduling.plan(mode, layout, PROCESS_SPECS, sched, spool=self.spool)
        self.controller, self.trajectory, self.case, self.mode = controller, trajectory, case, mode
        self.layout = layout
        self.bag_path = Path(bag_path).resolve() if bag_path is not None else None
        self.overrides = dict(overrides or {})
        cfg = system.config_dir()
        self.param_files = [cfg / f for f in system.COMMON_FILES] + \
            [cfg / system.scenario_file(trajectory, case)]
        for f in self.param_files:
            if not f.is_file():
                raise FileNotFoundError(f'parameter file {f} not found (run ./eha to build)')
        #: {file name: its YAML document}, each file read once (run_info, params.yaml)
        self.documents: dict[str, Any] = {f.name: yaml_doc.read(f) for f in self.param_files}
        scenario = self.documents[self.param_files[-1].name]
        self.duration = float(duration) if duration is not None else \
            float(scenario['plant']['ros__parameters']['duration'])
        self.ts = float(scenario['/**']['ros__parameters']['control_period'])
        self.log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix='eha-run-'))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        recording = self.bag_path is not None
        self.spool_dir = self.log_dir / 'spool' if self.spool else None
        self._plant_overrides = dict(plant_overrides or {})
        self._run_key: str | None = None
        sections = system.run_overrides(controller, mode, duration=self.duration,
                                        record=recording, bag_path=self.bag_path,
                                        run_info=self.run_info() if recording else None,
                                        overrides=self.overrides,
                                        plant_overrides=self._plant_overrides,
                                        spool_dir=self.spool_dir)
        over_file = self.log_dir / 'overrides.yaml'
        over_text = yaml.safe_dump(system.to_yaml(sections))
        over_file.write_text(over_text)
        self.documents[over_file.name] = yaml_doc.parse(over_text)
        self.param_files.append(over_file)
        self._domain_arg = domain_id
        self._on_status = on_status
        self._on_line = on_line
        self._shm_before: set[str] = set()
        self.lease: DomainLease | None = None
        self.domain_id: int | None = None
        self.warning = ''
        self.note = ''      # what the bag lacks that no node published (check_bag)
        self.procs: dict[str, ChildProcess] = {}
        self.recorder: ChildProcess | None = None

    def run_info(self) -> dict[str, str]:
        """What ran, as strings (the bag's custom_data; params.yaml keeps the files)."""
        files = {name: doc for name, doc in self.documents.items() if name != 'overrides.yaml'}
        return {'controller': self.controller, 'trajectory': self.trajectory,
                'case': self.case, 'mode': self.mode, 'layout': self.layout,
                'duration': repr(self.duration), 'software_version': software_version(),
                'gains': json.dumps(files.get('gains.yaml', {})),
                'plant': json.dumps(files.get('plant.yaml', {})),
                'scenario': json.dumps(files.get(system.scenario_file(self.trajectory,
                                                                       self.case), {})),
                'overrides': json.dumps(self.overrides)}

    @property
    def run_key(self) -> str:
        if self._run_key is None:
            self._run_key = os.environ.get(node_io.KEY_ENV) or secrets.token_hex(16)
        return self._run_key

    def env(self) -> dict[str, str]:
        env = dict(os.environ)
        env['ROS_DOMAIN_ID'] = str(self.domain_id)
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        # with the LOCALHOST range rmw_fastrtps sets its own transports (shared memory plus
        # UDPv4), so this matters only for another range that a user sets
        env.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'UDPv4')
        for name, value in system.dds_environment().items():
            env.setdefault(name, value)
        # the run key every process signs its samples with (eha_common.topics); yours if
        # EHA_RUN_KEY is set (so you can add a replacement node), else a new one per run
        env[node_io.KEY_ENV] = self.run_key
        env['PYTHONUNBUFFERED'] = '1'
        return env

    def host_env(self, env: Mapping[str, str], host: netns.Host) -> dict[str, str]:
        """Two-hosts: the environment of a process on ``host`` (a netns.Host): DDS discovery
        over the link (the SUBNET range, and the other host's address as a static peer, as
        on two real machines where multicast may not pass), UDPv4 as the only transport (no
        shared memory between the hosts), whatever the caller's environment says."""
        assert self.link is not None
        out = dict(env)
        out.pop('ROS_LOCALHOST_ONLY', None)
        out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
        out['ROS_STATIC_PEERS'] = self.link.peer(host.name).address
        out['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
        return out

    def start(self) -> 'System':
        self._shm_before = dds_shm_files()
        self.lease = DomainLease(self._domain_arg)
        self.domain_id = self.lease.domain_id
        env = self.env()
        if self.layout == netns.LAYOUT:
            netns.remove_stale()
            self.link = netns.new_link()    # before create: stop() removes what it made
            netns.create(self.link)
        recording = self.bag_path is not None
        if self.bag_path is not None:
            # an existing empty directory is this run's claim (run_scenario, claim_bag_dir)
            if os.path.lexists(self.bag_path) and not (
                    self.bag_path.is_dir() and not any(self.bag_path.iterdir())):
                raise FileExistsError(f'bag {self.bag_path} exists already')
            self.bag_path.parent.mkdir(parents=True, exist_ok=True)
        for _package, _exe, name, args in layouts.processes(self.layout, recording):
            if name is None:
                spec, log, key = SYSTEM, 'system.log', 'plant'
            else:
                spec, log, key = blocks.block(name) if name != 'recorder' else \
                    blocks.RECORDER, f'{name}.log', name
            cmd = node_command(spec, param_files=self.param_files, args=args)
            proc_env = env
            if self.link is not None:
                host = self.link.hosts[layouts.host_of(spec.name)]
                cmd, proc_env = netns.exec_prefix(host) + cmd, self.host_env(env, host)
            proc = ChildProcess(spec, cmd, proc_env, self.log_dir / log,
                                on_line=self._line_handler(spec.name),
                                sched=self.scheduling.get(spec.name), on_status=self._on_status)
            if key == 'recorder':
                self.recorder = proc
            else:
                self.procs[key] = proc
        return self

    def _line_handler(self, process: str) -> Callable[[str], None] | None:
        every = self._on_line
        if every is None:
            return None

        def handle(line: str) -> None:
            every(process, line)
        return handle

    def _others(self) -> list[tuple[str, ChildProcess]]:
        """(name, process) of every process other than the plant, the recorder last."""
        return [(n, p) for n, p in [*self.procs.items(), ('recorder', self.recorder)]
                if p is not None and n != 'plant']

    def exited(self) -> dict[str, int]:
        """{name: exit code} of the processes other than the plant that have exited."""
        return {name: code for name, p in self._others()
                if (code := p.popen.poll()) is not None}

    def failed_early(self) -> tuple[str, int] | None:
        """A process other than the plant that has already exited with an error."""
        for name, p in self._others():
            code = p.popen.poll()
            if code not in (None, 0):
                return name, code
        return None

    def check_bag(self) -> str:
        """Warning text if the finalised bag lacks samples (bagdir.check_bag; what no node
        published in real time goes to ``self.note``)."""
        assert self.bag_path is not None
        found = check_bag(self.bag_path, int(round(self.duration / self.ts)),
                          realtime=self.mode == 'realtime')
        self.note = found.note or self.note
        return found.warning

    def stop(self, plant_code: int | None = None) -> dict[str, ExitCode]:
        """Stop in order (plant, then the other nodes, the recorder last); exit codes.
        Two-hosts: then remove both network namespaces, whatever happened before."""
        try:
            return self._stop(plant_code)
        finally:
            if self.link is not None and self.link.made:
                self.link_stats = netns.stats(self.link.a)
                left = netns.remove(self.link)
                if left:
                    self.warning = self.warning or f'could not remove {", ".join(left)}'

    def _stop(self, plant_code: int | None) -> dict[str, ExitCode]:
        codes: dict[str, ExitCode] = {}
        plant = self.procs.get('plant')
        if plant is not None:
            codes['plant'] = plant_code if plant_code is not None else \
                next(iter(stop_processes([plant]).values()))
        codes.update(stop_processes([p for n, p in self.procs.items() if n != 'plant']))
        if self.recorder is not None:
            # a spooling recorder may lag (it runs on what the chain leaves): it merges the
            # rest once the nodes have closed their files
            codes.update(stop_processes([self.recorder],
                                        timeout=60.0 + (self.duration if self.spool else 0.0)))
        if self.lease is not None:
            self.lease.release()
        remove_stale_shm(self._shm_before)
        # only a run the plant finished itself (not one stopped early) must hold every sample
        if self.bag_path is not None and plant_code == 0 and self.bag_path.is_dir():
            self.warning = self.check_bag()
        return codes

    def write_params(self) -> str:
        """Keep the scenario's parameters in the bag directory (params.yaml)."""
        if self.bag_path is None or not self.bag_path.is_dir():
            return ''
        target = self.bag_path / 'params.yaml'
        tmp = self.bag_path / '.params.yaml.tmp'
        try:
            # whole or not at all (a full disk leaves no empty or partial params.yaml)
            with open(tmp, 'w') as f:
                f.write(yaml.safe_dump({
                    'controller': self.controller, 'trajectory': self.trajectory,
                    'case': self.case, 'mode': self.mode, 'layout': self.layout,
                    'duration': self.duration, 'domain_id': self.domain_id,
                    'overrides': self.overrides,
                    'parameter_files': {f.name: self.documents[f.name]
                                        for f in self.param_files},
                }, sort_keys=False))
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, target)
        except OSError as exc:
            with contextlib.suppress(OSError):
                tmp.unlink()
            return f'cannot write {target}: {exc.strerror or exc}'
        return ''
