"""Two emulated hosts on one machine: two network namespaces joined by a veth pair, for
``eha run --layout two-hosts`` (docs/scale.md section 4). Pure subprocess calls to ``ip``
(iproute2); no ROS imports.

Each host is a network namespace with its own ``lo`` (up) and one end of a veth pair with
an address of ``SUBNET`` (RFC 1918: ``10.213.0.1`` on host A, ``10.213.0.2`` on host B;
namespaces are isolated, so two runs may use the same addresses), multicast on and a route
for 224.0.0.0/4 over the link (DDS's SPDP multicast discovery). A process runs on a host as
``ip netns exec NS <command>``: ``ip`` execs the command in place (same PID, same
environment, same scheduling and CPU affinity; it only switches the network namespace and
remounts /sys), so the bringup's signals reach the node itself.

Names are unique per run: ``eha-<pid>-<n>-a/b`` for the namespaces, ``eha<pid>-<n>a/b`` for
the veth ends (at most 15 characters), ``<pid>`` the bringup's, ``<n>`` a counter of the
process. :func:`create` removes what it made when a step fails; :func:`remove` removes the
namespaces (which destroys the veth pair with them) and a veth end still in the root
namespace; :func:`remove_stale` removes what a bringup that died without cleaning up (SIGKILL)
left, named by a PID no longer running. Everything needs root (CAP_NET_ADMIN and
CAP_SYS_ADMIN); :func:`problem` says in one line why it cannot work here.
"""

import contextlib
import dataclasses
import itertools
import json
import os
import re
import shutil
import subprocess

#: the layout of ``eha run`` that uses this module
LAYOUT = 'two-hosts'
#: the link's addresses: host A, host B and the prefix length (RFC 1918 private range)
SUBNET = ('10.213.0.1', '10.213.0.2', 30)
#: DDS's discovery multicast (SPDP, 239.255.0.1) goes over the link by this route
MULTICAST = '224.0.0.0/4'
_NS = re.compile(r'^eha-(\d+)-(\d+)-[ab]$')
_DEV = re.compile(r'^eha(\d+)-(\d+)[ab]$')
_counter = itertools.count()


@dataclasses.dataclass
class Host:
    """One emulated host: its namespace, its end of the veth pair and its address."""

    name: str       # 'a' or 'b'
    netns: str
    dev: str
    address: str


@dataclasses.dataclass
class Link:
    """The two hosts of one run and what :func:`create` has made of them so far."""

    a: Host
    b: Host
    made: list[tuple[str, str]] = dataclasses.field(default_factory=list)  # (netns|dev, name)

    @property
    def hosts(self) -> dict[str, Host]:
        return {'a': self.a, 'b': self.b}

    def peer(self, host: str) -> Host:
        """The other host of ``host`` ('a' or 'b')."""
        return self.b if host == 'a' else self.a


def new_link(pid: int | None = None) -> Link:
    """The names and addresses of a new run's link (nothing created)."""
    pid = os.getpid() if pid is None else pid
    n = next(_counter)
    addr_a, addr_b, _ = SUBNET
    return Link(Host('a', f'eha-{pid}-{n}-a', f'eha{pid}-{n}a', addr_a),
                Host('b', f'eha-{pid}-{n}-b', f'eha{pid}-{n}b', addr_b))


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    r = subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30)
    if check and r.returncode != 0:
        msg = (r.stderr or r.stdout).strip().splitlines()
        raise RuntimeError(f'ip {" ".join(args)}: {msg[-1] if msg else f"exit {r.returncode}"}')
    return r


def problem(probe: bool = False) -> str | None:
    """Why two network namespaces cannot be made here (one line), or None. ``probe``: also
    make and remove a whole link (a container without CAP_SYS_ADMIN lists namespaces but
    cannot make one)."""
    if os.geteuid() != 0:
        return (f'the {LAYOUT} layout needs root (it creates network namespaces and a veth '
                'pair); run it as root, or use --layout processes')
    if shutil.which('ip') is None:
        return f'the {LAYOUT} layout needs the ip command (iproute2), which is not installed'
    r = _ip('netns', 'list', check=False)
    if r.returncode != 0:
        return f'ip netns is not available here: {(r.stderr or r.stdout).strip()}'
    if probe:
        link = new_link()
        try:
            create(link)
        except RuntimeError as exc:
            return str(exc)
        finally:
            remove(link)
    return None


def create(link: Link) -> Link:
    """Make both namespaces, the veth pair and the addresses and routes of ``link``.

    RuntimeError (one line) if a step fails, after removing whatever this call made."""
    _, _, prefix = SUBNET
    try:
        for h in (link.a, link.b):
            _ip('netns', 'add', h.netns)
            link.made.append(('netns', h.netns))
        _ip('link', 'add', link.a.dev, 'type', 'veth', 'peer', 'name', link.b.dev)
        link.made.append(('dev', link.a.dev))
        for h in (link.a, link.b):
            _ip('link', 'set', h.dev, 'netns', h.netns)
            _ip('-n', h.netns, 'link', 'set', 'lo', 'up')
            _ip('-n', h.netns, 'addr', 'add', f'{h.address}/{prefix}', 'dev', h.dev)
            _ip('-n', h.netns, 'link', 'set', h.dev, 'multicast', 'on', 'up')
            _ip('-n', h.netns, 'route', 'add', MULTICAST, 'dev', h.dev)
    except BaseException as exc:        # KeyboardInterrupt too: nothing half-made stays
        remove(link)
        if isinstance(exc, (RuntimeError, OSError, subprocess.SubprocessError)):
            raise RuntimeError(f'cannot create the {LAYOUT} network: {exc}') from None
        raise
    return link


def remove(link: Link) -> list[str]:
    """Remove what :func:`create` made of ``link`` (namespaces, then a veth end left in the
    root namespace); never raises. Returns what could not be removed."""
    left: list[str] = []
    for kind, name in reversed(link.made):
        if kind == 'netns':
            with contextlib.suppress(OSError, subprocess.SubprocessError):
                _ip('netns', 'delete', name, check=False)
            if name in namespaces():
                left.append(name)
        elif name in links():      # still in the root namespace (create failed before moving)
            with contextlib.suppress(OSError, subprocess.SubprocessError):
                _ip('link', 'delete', name, check=False)
            if name in links():
                left.append(name)
    link.made.clear()
    return left


def exec_prefix(host: Host) -> list[str]:
    """The command prefix that runs a command on ``host``."""
    return ['ip', 'netns', 'exec', host.netns]


def stats(host: Host) -> dict[str, int]:
    """{'tx_bytes', 'rx_bytes', 'tx_packets', 'rx_packets'} of ``host``'s veth end, or {}."""
    try:
        r = _ip('-n', host.netns, '-s', '-j', 'link', 'show', 'dev', host.dev)
        s = json.loads(r.stdout)[0]['stats64']
    except (RuntimeError, OSError, subprocess.SubprocessError, ValueError, LookupError):
        return {}
    return {'tx_bytes': s['tx']['bytes'], 'rx_bytes': s['rx']['bytes'],
            'tx_packets': s['tx']['packets'], 'rx_packets': s['rx']['packets']}


def namespaces() -> set[str]:
    """The names of every network namespace ``ip netns`` lists."""
    try:
        r = _ip('netns', 'list', check=False)
    except (OSError, subprocess.SubprocessError):
        return set()
    return {line.split()[0] for line in r.stdout.splitlines() if line.strip()}


def links() -> set[str]:
    """The names of the network interfaces of the root namespace."""
    try:
        r = _ip('-j', 'link', 'show', check=False)
        return {d['ifname'] for d in json.loads(r.stdout or '[]')}
    except (OSError, subprocess.SubprocessError, ValueError, LookupError):
        return set()


def ours(pid: int | None = None) -> set[str]:
    """The namespaces and root-namespace interfaces named by this module (of ``pid`` only,
    if given)."""
    def match(rx: re.Pattern[str], name: str) -> bool:
        m = rx.match(name)
        return m is not None and (pid is None or int(m.group(1)) == pid)
    return ({n for n in namespaces() if match(_NS, n)} | {d for d in links() if match(_DEV, d)})


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale() -> list[str]:
    """Remove the namespaces and veth ends of bringups that are no longer running (killed
    with SIGKILL before they could clean up); returns their names."""
    stale: list[str] = []
    for name in sorted(ours()):
        m = _NS.match(name) or _DEV.match(name)
        assert m is not None            # ours() matched it
        if _alive(int(m.group(1))):
            continue
        with contextlib.suppress(OSError, subprocess.SubprocessError):
            if _NS.match(name):
                _ip('netns', 'delete', name, check=False)
            else:
                _ip('link', 'delete', name, check=False)
        stale.append(name)
    return stale
