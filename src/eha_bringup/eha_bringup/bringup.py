"""Starting the whole system in one of two layouts of the same nodes (eha_common.blocks):

- ``composed``: one process (``eha_system``) holds every block and the recorder as separate
  rclpy nodes (the default: deliveries inside one process cost about 15 times less);
- ``processes``: one process per block, each its own executable (``ros2 run``), the
  recorder in another;
- ``two-hosts`` (``eha run`` only, root): the processes of ``processes`` on two emulated
  hosts, two network namespaces joined by a veth pair (:mod:`eha_bringup.netns`): the
  plant and the force loop on host A, the other blocks and the recorder on host B
  (:func:`eha_bringup.system.host_a`), each started as ``ip netns exec NS <its command>``
  with DDS discovery over the link (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``, the other
  host's address in ``ROS_STATIC_PEERS``) and UDPv4 as the only transport (no shared
  memory); the recorder subscribes (no spools: docs/scale.md section 4); both namespaces
  are removed when the run ends, whatever happened (:meth:`System.stop`), and those of a
  bringup killed before it could are removed by the next two-hosts run.

:func:`run_scenario` is what ``eha run`` and ``eha compare`` call. It

- picks its own ROS_DOMAIN_ID (a free one, held with a lock file so two runs on one machine
  never share it; overridable) and keeps discovery on localhost;
- records the processes layout through spools (eha_common.spool: each node appends what it
  publishes to a file of its own in the run's log directory, the recorder merges them;
  lossless by construction in both modes); ``System(spool=False)`` subscribes instead;
- starts the recorder first (when recording), then the nodes, each with the common and the
  scenario's parameter files from ``eha_bringup/config`` plus an overrides file; every
  process publishes synchronously with the project's Fast DDS profile
  (:func:`eha_bringup.system.dds_environment`); in lockstep with a recorder the plant waits
  for the recorder's acknowledgements (lossless by construction);
- schedules every process as :mod:`eha_bringup.scheduling` derives from the block table: in
  real time the critical path (plant, force loop) at SCHED_FIFO priority 60, the other
  blocks below it, where the OS permits it, as ros2_control does for its control loop; in
  lockstep with the processes layout SCHED_BATCH, each process pinned to one half of the
  CPUs (about twice the speed on two cores); ``sched='normal'`` leaves the OS defaults;
- claims the bag directory first, atomically (``os.mkdir``): of two runs with the same bag
  name the loser stops at once, before it starts anything, and never touches the winner's
  files; a bag name that would leave the bags directory, or a bags directory that cannot be
  one, is refused the same way (:func:`bag_name_problem`, :func:`bags_dir_problem`);
- shows progress (sim time / duration, speed factor) from the plant's log, and echoes every
  process's WARN and ERROR lines to the console, at most one per node per second
  (:class:`LogEcho`; the composed layout's one log is throttled per ``[node]`` tag);
- stops the run at once when the recorder fails (disk full: one line naming the cause) and,
  in lockstep, when any other node exits; in real time a node other than the plant that
  exits is reported at once and the run goes on to its end (the plant's watchdog makes the
  valve safe), then fails;
- when the plant finishes (or fails, or any process exits with an error, or on Ctrl-C)
  stops the nodes with SIGINT, the recorder last so that it drains and finalises the bag,
  checks every exit code and, from the finalised bag, that it holds every sample.
"""

import contextlib
import dataclasses
import fcntl
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml
from eha_analysis.bag import BagError, lost_samples, missing_samples, missing_text, open_bag

from eha_bringup import netns, scheduling, system
from eha_common import blocks
from eha_common import topics as node_io

#: the composed layout's process
SYSTEM = blocks.Block('system', 'eha_bringup', 'eha_system', '', (), (), '', sim_time=False,
                      priority=60)
#: every process a run may start (the blocks, the recorder, the composed layout's process)
PROCESS_SPECS = (*blocks.BLOCKS, blocks.RECORDER, SYSTEM)

LOCK_DIR = Path(tempfile.gettempdir()) / 'eha-domain-locks'
_PROGRESS = re.compile(r'(?:progress|run complete): t = ([0-9.]+) s.*\(([0-9.]+)x real time\)')
#: a ROS log line: [LEVEL] [stamp] [node]: text
_ROS_LINE = re.compile(r'^\[(DEBUG|INFO|WARN|ERROR|FATAL)\] \[[0-9.]+\] \[([^\]]+)\]')
#: a node's own one-line error outside the ROS logger ("recorder: error: ...")
_PLAIN_ERROR = re.compile(r'(?:^|[\s:\]])(?:error|warning):', re.IGNORECASE)
#: the recorder's one line when a write fails (disk full)
_RECORDING_STOPPED = re.compile(r'\[recorder\]: recording stopped: (.*)$')


def bag_name_problem(name):
    """Why ``name`` cannot be a bag directory name inside the bags directory, or None."""
    seps = {os.sep, '/'} | ({os.altsep} if os.altsep else set())
    if not name or not name.strip():
        return 'the bag name is empty'
    if any(c in name for c in seps) or '..' in name or name == '.' or '\0' in name:
        return (f'bag name {name!r} would leave the bags directory (no path separators, '
                f'no "..": use --bags-dir for the location)')
    return None


def _read_only(path):
    try:
        return bool(os.statvfs(path).f_flag & os.ST_RDONLY)
    except OSError:
        return False


def bags_dir_problem(bags_dir):
    """Why ``bags_dir`` cannot hold a new bag directory, or None. Creates nothing."""
    path = Path(bags_dir)
    for p in (path, *path.absolute().parents):
        if os.path.lexists(p) and not p.exists():
            return f'{path}: {p} is a dangling symbolic link'
        if not p.exists():
            continue
        if not p.is_dir():
            return (f'{path}: exists and is not a directory' if p == path else
                    f'{path}: cannot be a directory, {p} is a file')
        if _read_only(p):
            return f'{path}: {p} is on a read-only file system'
        if not os.access(p, os.W_OK | os.X_OK):
            return f'{path}: {p} is not writable'
        return None
    return None


def claim_bag_dir(bag_path):
    """Create ``bag_path`` (and missing parents) atomically as this run's bag directory.

    FileExistsError if it exists (another run holds it); RuntimeError (one line) if it cannot
    be created. Returns the parents it created (removed again by :func:`release_bag_dir`)."""
    bag_path = Path(bag_path)
    created = []
    for p in reversed(bag_path.parents):
        if not p.exists():
            try:
                os.mkdir(p)
                created.append(p)
            except FileExistsError:
                pass
            except OSError as exc:
                release_bag_dir(None, created)
                raise RuntimeError(f'cannot create the bags directory {p}: '
                                   f'{exc.strerror or exc}') from None
    try:
        os.mkdir(bag_path)
    except FileExistsError:
        release_bag_dir(None, created)
        raise FileExistsError(f'bag {bag_path} exists already (choose another --bag name)') \
            from None
    except OSError as exc:
        release_bag_dir(None, created)
        raise RuntimeError(f'cannot create the bag directory {bag_path}: '
                           f'{exc.strerror or exc}') from None
    return created


def release_bag_dir(bag_path, created=()):
    """Remove ``bag_path`` if it is still empty, then the parents :func:`claim_bag_dir`
    created if they are empty; True if the bag directory is gone."""
    gone = True
    if bag_path is not None:
        try:
            os.rmdir(bag_path)
        except FileNotFoundError:
            pass
        except OSError:
            gone = False
    for p in reversed(list(created)):
        with contextlib.suppress(OSError):
            os.rmdir(p)
    return gone


class LogEcho:
    """Echo the WARN, ERROR and FATAL lines of every process to ``out``, at most one line per
    node and ``period``; a node's next echoed line is preceded by the count of its lines
    suppressed meanwhile (:meth:`flush` reports what is still suppressed at the end).

    The node is the ROS log line's ``[node]`` tag (the composed layout's processes share one
    log), else the process's name, which then prefixes the echoed line."""

    def __init__(self, out, period=1.0, clock=time.monotonic, before_write=None):
        self.out, self.period, self.clock = out, float(period), clock
        self._before = before_write
        self._lock = threading.Lock()
        self._last = {}
        self._suppressed = {}
        self.echoed = 0

    def classify(self, process, line):
        """(node, text to echo) if ``line`` is a warning or an error, else None."""
        line = line.rstrip('\n')
        m = _ROS_LINE.match(line)
        if m:
            return (m.group(2), line) if m.group(1) in ('WARN', 'ERROR', 'FATAL') else None
        if _PLAIN_ERROR.search(line):
            return process, f'[{process}] {line}'
        return None

    def __call__(self, process, line):
        hit = self.classify(process, line)
        if hit is None:
            return
        node, text = hit
        with self._lock:
            now = self.clock()
            last = self._last.get(node)
            if last is not None and now - last < self.period:
                self._suppressed[node] = self._suppressed.get(node, 0) + 1
                return
            self._last[node] = now
            lines = []
            n = self._suppressed.pop(node, 0)
            if n:
                lines.append(f'[{node}] ({n} more warning/error line{"s" * (n != 1)} '
                             f'suppressed)')
            lines.append(text)
            self._write(lines)

    def flush(self):
        with self._lock:
            lines = [f'[{node}] ({n} more warning/error line{"s" * (n != 1)} suppressed; '
                     f'see the log)' for node, n in self._suppressed.items() if n]
            self._suppressed.clear()
            if lines:
                self._write(lines)

    def _write(self, lines):
        if self._before is not None:
            self._before()
        for text in lines:
            self.out.write(text + '\n')
        self.echoed += len(lines)
        with contextlib.suppress(Exception):
            self.out.flush()


@dataclasses.dataclass
class RunOutcome:
    returncode: int
    bag_path: Path | None
    wall_time: float
    sim_time: float
    exit_codes: dict
    log_dir: Path
    message: str = ''
    #: two-hosts: the byte and packet counts of host A's end of the link (netns.stats)
    link_stats: dict = dataclasses.field(default_factory=dict)


class DomainLease:
    """An exclusive ROS_DOMAIN_ID on this machine, held until :meth:`release`.

    The least recently released domain is taken first: the graph of a domain keeps a killed
    participant until its DDS lease expires, and a new run there would see the old run's
    nodes as foreign writers."""

    def __init__(self, domain_id=None):
        LOCK_DIR.mkdir(parents=True, exist_ok=True)
        if domain_id is not None:
            candidates = [domain_id]
        else:
            shuffled = random.Random(os.getpid() ^ time.time_ns()).sample(range(1, 101), 100)

            def last_used(d):
                try:
                    return (LOCK_DIR / f'{d}.lock').stat().st_mtime
                except OSError:
                    return 0.0
            candidates = sorted(shuffled, key=last_used)
        for d in candidates:
            fd = os.open(LOCK_DIR / f'{d}.lock', os.O_CREAT | os.O_RDWR, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                if domain_id is not None:
                    raise RuntimeError(f'ROS_DOMAIN_ID {d} is in use by another eha run') from None
                continue
            self.domain_id, self._fd = d, fd
            return
        raise RuntimeError('no free ROS_DOMAIN_ID in 1-100')

    def release(self):
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.utime(LOCK_DIR / f'{self.domain_id}.lock')   # released now
            os.close(self._fd)
            self._fd = None


def executable(spec):
    """``<prefix>/lib/<package>/<executable>``, the path ``ros2 run`` uses."""
    from ament_index_python.packages import get_package_prefix
    return Path(get_package_prefix(spec.package)) / 'lib' / spec.package / spec.executable


def node_command(spec, *, param_files, args=()):
    """The command line of one process: its executable, ``args``, then the ROS arguments
    (a block's process gets its node name remapped; the composed process holds them all)."""
    cmd = [str(executable(spec)), *args, '--ros-args']
    if spec is not SYSTEM:
        cmd += ['-r', f'__node:={spec.name}']
    for f in param_files:
        cmd += ['--params-file', str(f)]
    return cmd


SHM_DIR = Path('/dev/shm')


def dds_shm_files():
    """Fast DDS shared-memory segments, locks and port semaphores in /dev/shm."""
    return {p.name for p in SHM_DIR.glob('*fastrtps*')} if SHM_DIR.is_dir() else set()


def _in_use(names):
    """The subset of /dev/shm names some process still maps or holds open."""
    used = set()
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            maps = Path(f'/proc/{pid}/maps').read_text()
            fds = [os.readlink(f'/proc/{pid}/fd/{fd}') for fd in os.listdir(f'/proc/{pid}/fd')]
        except OSError:
            continue
        text = maps + '\n'.join(fds)
        used.update(n for n in names if n in text)
    return used


def remove_stale_shm(before):
    """Remove the Fast DDS /dev/shm files that appeared since ``before`` and that no process
    uses any more: what a node killed with SIGKILL leaves behind (a clean exit removes its
    own). Returns the names removed."""
    new = dds_shm_files() - set(before)
    stale = new - _in_use(new)
    for name in stale:
        with contextlib.suppress(OSError):
            (SHM_DIR / name).unlink()
    return stale


class _Proc:
    def __init__(self, spec, cmd, env, log_path, on_line=None, sched=None):
        self.spec = spec
        self.log_path = log_path
        self._log = open(log_path, 'w')  # noqa: SIM115 - closed in wait()
        self.popen = subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      start_new_session=True, text=True, bufsize=1,
                                      preexec_fn=sched.apply if sched else None)
        self._reader = threading.Thread(target=self._pump, args=(on_line,), daemon=True)
        self._reader.start()

    def _pump(self, on_line):
        with self.popen.stdout:         # closed at its end (the process's output ended)
            for line in self.popen.stdout:
                self._log.write(line)
                self._log.flush()
                if on_line is not None:
                    on_line(line)

    def alive(self):
        return self.popen.poll() is None

    def signal(self, sig):
        if self.alive():
            with contextlib.suppress(ProcessLookupError):
                self.popen.send_signal(sig)

    def wait(self, timeout):
        try:
            code = self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return None
        self._reader.join(2.0)
        self._log.close()
        return code

    def tail(self, n=8):
        try:
            return ''.join(Path(self.log_path).read_text().splitlines(keepends=True)[-n:])
        except OSError:
            return ''


def _stop(procs, sig=signal.SIGINT, timeout=20.0):
    """Signal, wait, escalate; return {name: exit code}."""
    codes = {}
    for p in procs:
        p.signal(sig)
    for p in procs:
        code = p.wait(timeout)
        if code is None:
            p.signal(signal.SIGTERM)
            code = p.wait(3.0)
        if code is None:
            p.signal(signal.SIGKILL)
            code = p.wait(3.0)
            code = 'killed' if code is None else code
        codes[p.spec.name] = code
    return codes


def software_version():
    """``<package version>+<git commit>`` of this tree ('unknown' parts where not known)."""
    try:
        from importlib.metadata import version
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
    and returns exit codes.
    """

    def __init__(self, controller, trajectory, case, *, mode='lockstep', layout='composed',
                 duration=None, bag_path=None, overrides=None, domain_id=None, log_dir=None,
                 plant_overrides=None, on_plant_line=None, sched='auto', on_line=None,
                 spool=True):
        if layout not in ('composed', *system.PER_PROCESS):
            raise ValueError(f'unknown layout {layout!r} (composed, '
                             f'{", ".join(system.PER_PROCESS)})')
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
        self.link = None
        self.link_stats = {}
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
        scenario = yaml.safe_load(self.param_files[-1].read_text())
        self.duration = float(duration) if duration is not None else \
            float(scenario['plant']['ros__parameters']['duration'])
        self.ts = float(scenario['/**']['ros__parameters']['control_period'])
        self.log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix='eha-run-'))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        recording = self.bag_path is not None
        self.spool_dir = self.log_dir / 'spool' if self.spool else None
        self._plant_overrides = dict(plant_overrides or {})
        sections = system.run_overrides(controller, mode, duration=self.duration,
                                        record=recording, bag_path=self.bag_path,
                                        run_info=self.run_info() if recording else None,
                                        overrides=self.overrides,
                                        plant_overrides=self._plant_overrides,
                                        spool_dir=self.spool_dir)
        over_file = self.log_dir / 'overrides.yaml'
        over_file.write_text(yaml.safe_dump(system.to_yaml(sections)))
        self.param_files.append(over_file)
        self._domain_arg = domain_id
        self._on_plant_line = on_plant_line
        self._on_line = on_line
        self.lease = None
        self.warning = ''
        self.note = ''      # what the bag lacks that no node published (check_bag)
        self.procs = {}
        self.recorder = None

    def run_info(self):
        """What ran, as strings (the bag's custom_data; params.yaml keeps the files)."""
        files = {f.name: yaml.safe_load(f.read_text()) for f in self.param_files
                 if f.name != 'overrides.yaml'}
        return {'controller': self.controller, 'trajectory': self.trajectory,
                'case': self.case, 'mode': self.mode, 'layout': self.layout,
                'duration': repr(self.duration), 'software_version': software_version(),
                'gains': json.dumps(files.get('gains.yaml', {})),
                'plant': json.dumps(files.get('plant.yaml', {})),
                'scenario': json.dumps(files.get(system.scenario_file(self.trajectory,
                                                                       self.case), {})),
                'overrides': json.dumps(self.overrides)}

    @property
    def run_key(self):
        if getattr(self, '_run_key', None) is None:
            import secrets
            self._run_key = os.environ.get(node_io.KEY_ENV) or secrets.token_hex(16)
        return self._run_key

    def env(self):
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

    def host_env(self, env, host):
        """Two-hosts: the environment of a process on ``host`` (a netns.Host): DDS discovery
        over the link (the SUBNET range, and the other host's address as a static peer, as
        on two real machines where multicast may not pass), UDPv4 as the only transport (no
        shared memory between the hosts), whatever the caller's environment says."""
        env = dict(env)
        env.pop('ROS_LOCALHOST_ONLY', None)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
        env['ROS_STATIC_PEERS'] = self.link.peer(host.name).address
        env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
        return env

    def start(self):
        self._shm_before = dds_shm_files()
        self.lease = DomainLease(self._domain_arg)
        self.domain_id = self.lease.domain_id
        env = self.env()
        if self.layout == netns.LAYOUT:
            netns.remove_stale()
            self.link = netns.new_link()    # before create: stop() removes what it made
            netns.create(self.link)
        recording = self.bag_path is not None
        if recording:
            # an existing empty directory is this run's claim (run_scenario, claim_bag_dir)
            if os.path.lexists(self.bag_path) and not (
                    self.bag_path.is_dir() and not any(self.bag_path.iterdir())):
                raise FileExistsError(f'bag {self.bag_path} exists already')
            self.bag_path.parent.mkdir(parents=True, exist_ok=True)
        for _package, _exe, name, args in system.processes(self.layout, recording):
            if name is None:
                spec, log, key = SYSTEM, 'system.log', 'plant'
            else:
                spec, log, key = blocks.block(name) if name != 'recorder' else \
                    blocks.RECORDER, f'{name}.log', name
            cmd = node_command(spec, param_files=self.param_files, args=args)
            proc_env = env
            if self.link is not None:
                host = self.link.hosts[system.host_of(spec.name)]
                cmd, proc_env = netns.exec_prefix(host) + cmd, self.host_env(env, host)
            proc = _Proc(spec, cmd, proc_env, self.log_dir / log,
                         on_line=self._line_handler(key, spec.name),
                         sched=self.scheduling.get(spec.name))
            if key == 'recorder':
                self.recorder = proc
            else:
                self.procs[key] = proc
        return self

    def _line_handler(self, key, process):
        plant = self._on_plant_line if key == 'plant' else None
        every = self._on_line
        if every is None:
            return plant

        def handle(line):
            if plant is not None:
                plant(line)
            every(process, line)
        return handle

    def exited(self):
        """{name: exit code} of the processes other than the plant that have exited."""
        out = {}
        for name, p in [*self.procs.items(), ('recorder', self.recorder)]:
            if p is None or name == 'plant':
                continue
            code = p.popen.poll()
            if code is not None:
                out[name] = code
        return out

    def failed_early(self):
        """A process other than the plant that has already exited with an error."""
        for name, p in [*self.procs.items(), ('recorder', self.recorder)]:
            if p is None or name == 'plant':
                continue
            code = p.popen.poll()
            if code not in (None, 0):
                return name, code
        return None

    def check_bag(self):
        """Warning text if the finalised bag lacks samples (computed from the bag).

        Recorded through spools, the bag says what the nodes published: then only a published
        sample the bag lacks is a loss (warned); in real time, a step a node skipped (a late
        period, never published) goes to ``self.note``, as the timing figures count it."""
        steps = int(round(self.duration / self.ts))
        try:
            missing = missing_samples(bag := open_bag(self.bag_path), steps)   # opened once
            lost = lost_samples(bag)
        except BagError as exc:
            return f'the bag cannot be read: {exc}'
        if lost is None or self.mode != 'realtime':
            text = missing_text(missing, steps)
            return f'the bag {text}' if text else ''
        unpublished = {t: n - lost[t] for t, n in missing.items()}
        text = missing_text(unpublished, steps)
        if text:
            self.note = (f'the nodes skipped steps in real time: the bag {text}, none of them '
                         'published (the bag holds every published sample)')
        lost_parts = [f'{n} on {t}' for t, n in sorted(lost.items()) if n > 0]
        return ('the recording lost published samples: ' + ', '.join(lost_parts)
                if lost_parts else '')

    def stop(self, plant_code=None):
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

    def _stop(self, plant_code):
        codes = {}
        plant = self.procs.get('plant')
        if plant is not None:
            codes['plant'] = plant_code if plant_code is not None else \
                next(iter(_stop([plant]).values()))
        codes.update(_stop([p for n, p in self.procs.items() if n != 'plant']))
        if self.recorder is not None:
            # a spooling recorder may lag (it runs on what the chain leaves): it merges the
            # rest once the nodes have closed their files
            codes.update(_stop([self.recorder],
                               timeout=60.0 + (self.duration if self.spool else 0.0)))
        if self.lease is not None:
            self.lease.release()
        remove_stale_shm(getattr(self, '_shm_before', set()))
        # only a run the plant finished itself (not one stopped early) must hold every sample
        if self.bag_path is not None and plant_code == 0 and self.bag_path.is_dir():
            self.warning = self.check_bag()
        return codes

    def write_params(self):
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
                    'duration': self.duration, 'domain_id': getattr(self, 'domain_id', None),
                    'overrides': self.overrides,
                    'parameter_files': {f.name: yaml.safe_load(f.read_text())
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


def run_scenario(controller, trajectory, case, *, mode='lockstep', layout='composed',
                 duration=None, record=True, bag_name=None, bags_dir='bags', overrides=None,
                 progress=True, domain_id=None, out=sys.stderr, sched='auto',
                 echo_period=1.0):
    """Run one scenario through the ROS 2 nodes; see the module docstring.

    Raises, with nothing started and nothing left behind: FileExistsError if the bag exists
    (another run claimed it), RuntimeError (one line) for a bag name or bags directory that
    cannot be used, FileNotFoundError for a missing parameter file."""
    t_start = time.monotonic()
    name = bag_name or system.default_bag_name(controller, trajectory, case, mode)
    bag_path, created = None, []
    if record:
        problem = bag_name_problem(name) or bags_dir_problem(bags_dir)
        if problem:
            raise RuntimeError(problem)
        bag_path = (Path(bags_dir) / name).resolve()
        created = claim_bag_dir(bag_path)     # atomic: the loser of a race stops here
    state = {'sim': 0.0, 'speed': 0.0, 'shown': 0.0, 'drawn': False, 'recorder_error': None}
    tty = progress and hasattr(out, 'isatty') and out.isatty()

    def clear_progress():
        if state['drawn']:
            out.write('\r\033[K')
            state['drawn'] = False

    echo = LogEcho(out, echo_period, before_write=clear_progress)

    def on_line(process, line):
        m = _RECORDING_STOPPED.search(line.rstrip())
        if m and state['recorder_error'] is None:
            state['recorder_error'] = m.group(1).strip()
        echo(process, line)

    def on_plant_line(line):
        m = _PROGRESS.search(line)
        if m:
            state['sim'], state['speed'] = float(m.group(1)), float(m.group(2))
            if progress:
                text = (f'{name}: sim {state["sim"]:6.2f} / {sysm.duration:g} s, '
                        f'{state["speed"]:.2f}x real time')
                if tty:
                    out.write('\r' + text + '   ')
                    out.flush()
                    state['drawn'] = True
                elif time.monotonic() - state['shown'] > 5.0:
                    out.write(text + '\n')
                    state['shown'] = time.monotonic()

    try:
        sysm = System(controller, trajectory, case, mode=mode, layout=layout,
                      duration=duration, bag_path=bag_path, overrides=overrides,
                      domain_id=domain_id, log_dir=tempfile.mkdtemp(prefix=f'eha-{name}-'),
                      on_plant_line=on_plant_line, on_line=on_line, sched=sched)
    except BaseException:
        if bag_path is not None:
            release_bag_dir(bag_path, created)
        raise
    message = ''
    plant_code = None
    interrupted = False
    previous = signal.getsignal(signal.SIGINT)

    def on_signal(signum, frame):
        nonlocal interrupted
        interrupted = True

    def tail(pname):
        return (sysm.recorder if pname == 'recorder' else sysm.procs[pname]).tail()

    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:
        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
    codes = {}
    died = {}           # real time: nodes that exited during the run (the run goes on)
    try:
        try:
            sysm.start()
            plant = sysm.procs['plant']
            while not interrupted:
                plant_code = plant.wait(0.1)
                if plant_code is not None:
                    break
                failed = {n: c for n, c in sysm.exited().items() if c != 0 and n not in died}
                if not failed:
                    continue
                pname, code = next(iter(failed.items()))
                if pname == 'recorder' or mode != 'realtime':
                    # the recording is the run's product; lockstep cannot go on without
                    # every node
                    message = f'{pname} exited with {code} during the run:\n' + tail(pname)
                    break
                for pname, code in failed.items():
                    died[pname] = code
                    clear_progress()
                    out.write(f'eha: {pname} exited with {code} during the run; the run goes '
                              'on to its end (the plant\'s watchdog makes the valve safe)\n')
                    out.flush()
            if interrupted and plant_code is None:
                message = 'interrupted'
        finally:
            codes = sysm.stop(plant_code)
            echo.flush()
            if tty:
                out.write('\n')
            if main_thread:
                signal.signal(signal.SIGINT, previous)
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
    except BaseException:
        if bag_path is not None:
            release_bag_dir(bag_path, created)
        raise
    if not message and died:
        message = '; '.join(f'{n} exited with {c} during the run' for n, c in died.items()) \
            + ':\n' + tail(next(iter(died)))
    recorder_error = state['recorder_error']
    if recorder_error:
        message = f'recording failed: {recorder_error}'
    params_error = ''
    if bag_path is not None and release_bag_dir(bag_path, created):
        bag_path = None     # nothing was recorded (the system failed before the recorder)
    else:
        params_error = sysm.write_params()
    if sysm.warning and not recorder_error:
        out.write(f'warning: {sysm.warning}\n')
    if sysm.note:
        out.write(f'note: {sysm.note}\n')
    ok = all(c == 0 for c in codes.values()) and not message and not params_error
    if not ok and not message:
        bad = {k: v for k, v in codes.items() if v != 0}
        message = params_error or f'processes exited with {bad}'
        if codes.get('plant') not in (0, None):
            message += '\nplant log:\n' + sysm.procs['plant'].tail()
    if sysm.warning and ok:
        ok, message = False, sysm.warning
    rc = 0 if ok and not interrupted else (130 if interrupted else 1)
    return RunOutcome(returncode=rc, bag_path=bag_path, wall_time=time.monotonic() - t_start,
                      sim_time=state['sim'], exit_codes=codes, log_dir=sysm.log_dir,
                      message=message, link_stats=sysm.link_stats)
