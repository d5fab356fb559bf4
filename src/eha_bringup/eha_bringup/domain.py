"""A run's own DDS domain on this machine: an exclusive ROS_DOMAIN_ID, held with a lock
file so that two runs never share one, and the Fast DDS shared-memory files a killed node
leaves behind, removed at the end of the run."""

import contextlib
import fcntl
import os
import random
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

LOCK_DIR = Path(tempfile.gettempdir()) / 'eha-domain-locks'
SHM_DIR = Path('/dev/shm')


class DomainLease:
    """An exclusive ROS_DOMAIN_ID on this machine, held until :meth:`release`.

    The least recently released domain is taken first: the graph of a domain keeps a killed
    participant until its DDS lease expires, and a new run there would see the old run's
    nodes as foreign writers."""

    def __init__(self, domain_id: int | None = None) -> None:
        LOCK_DIR.mkdir(parents=True, exist_ok=True)
        if domain_id is not None:
            candidates = [domain_id]
        else:
            shuffled = random.Random(os.getpid() ^ time.time_ns()).sample(range(1, 101), 100)

            def last_used(d: int) -> float:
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
            self.domain_id: int = d
            self._fd: int | None = fd
            return
        raise RuntimeError('no free ROS_DOMAIN_ID in 1-100')

    def release(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.utime(LOCK_DIR / f'{self.domain_id}.lock')   # released now
            os.close(self._fd)
            self._fd = None


def dds_shm_files() -> set[str]:
    """Fast DDS shared-memory segments, locks and port semaphores in /dev/shm."""
    return {p.name for p in SHM_DIR.glob('*fastrtps*')} if SHM_DIR.is_dir() else set()


def _in_use(names: set[str]) -> set[str]:
    """The subset of /dev/shm names some process still maps or holds open."""
    used: set[str] = set()
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            maps = Path(f'/proc/{pid}/maps').read_text()
            fds = [os.readlink(f'/proc/{pid}/fd/{fd}') for fd in os.listdir(f'/proc/{pid}/fd')]
        except OSError:
            continue
        text = maps + '\n'.join(fds)
        used.update(n for n in names if n in text)
    return used


def remove_stale_shm(before: Iterable[str]) -> set[str]:
    """Remove the Fast DDS /dev/shm files that appeared since ``before`` and that no process
    uses any more: what a node killed with SIGKILL leaves behind (a clean exit removes its
    own). Returns the names removed."""
    new = dds_shm_files() - set(before)
    stale = new - _in_use(new)
    for name in stale:
        with contextlib.suppress(OSError):
            (SHM_DIR / name).unlink()
    return stale
