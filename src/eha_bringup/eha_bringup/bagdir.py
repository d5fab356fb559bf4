"""A run's bag directory: its name, its atomic claim, and the check of the finalised bag.

- :func:`default_bag_name`: unique per run, timestamped as rosbag2 names its bags;
- :func:`bag_name_problem`, :func:`bags_dir_problem`: why a name or a bags directory cannot
  be used (nothing created), so that a run stops before it starts anything;
- :func:`claim_bag_dir`: ``os.mkdir``, atomic: of two runs with the same bag name the loser
  stops at once and never touches the winner's files; :func:`release_bag_dir` removes the
  claim again while it is empty;
- :func:`check_bag`: what the finalised bag lacks, computed from the bag.
"""

import contextlib
import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import NamedTuple

from eha_analysis.bag import BagError, lost_samples, missing_samples, missing_text, open_bag


def default_bag_name(controller: str, trajectory: str, case: str, mode: str) -> str:
    """Unique per run, timestamped as rosbag2 names its bags."""
    ms = time.time_ns() // 1_000_000 % 1000
    return f'{controller}_{trajectory}_{case}_{mode}_{time.strftime("%Y%m%d-%H%M%S")}-{ms:03d}'


def bag_name_problem(name: str) -> str | None:
    """Why ``name`` cannot be a bag directory name inside the bags directory, or None."""
    seps = {os.sep, '/'} | ({os.altsep} if os.altsep else set())
    if not name or not name.strip():
        return 'the bag name is empty'
    if any(c in name for c in seps) or '..' in name or name == '.' or '\0' in name:
        return (f'bag name {name!r} would leave the bags directory (no path separators, '
                f'no "..": use --bags-dir for the location)')
    return None


def _read_only(path: Path) -> bool:
    try:
        return bool(os.statvfs(path).f_flag & os.ST_RDONLY)
    except OSError:
        return False


def bags_dir_problem(bags_dir: str | os.PathLike[str]) -> str | None:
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


def claim_bag_dir(bag_path: str | os.PathLike[str]) -> list[Path]:
    """Create ``bag_path`` (and missing parents) atomically as this run's bag directory.

    FileExistsError if it exists (another run holds it); RuntimeError (one line) if it cannot
    be created. Returns the parents it created (removed again by :func:`release_bag_dir`)."""
    bag_path = Path(bag_path)
    created: list[Path] = []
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


def release_bag_dir(bag_path: str | os.PathLike[str] | None,
                    created: Iterable[Path] = ()) -> bool:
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


class BagCheck(NamedTuple):
    """What :func:`check_bag` found: a warning (a loss: the run fails) and a note."""

    warning: str
    note: str


def check_bag(bag_path: Path, steps: int, realtime: bool) -> BagCheck:
    """What the finalised bag of a run of ``steps`` control periods lacks.

    Recorded through spools, the bag says what the nodes published: then only a published
    sample the bag lacks is a loss (the warning); in real time, a step a node skipped (a
    late period, never published) goes to the note, as the timing figures count it."""
    try:
        missing = missing_samples(bag := open_bag(bag_path), steps)   # opened once
        lost = lost_samples(bag)
    except BagError as exc:
        return BagCheck(f'the bag cannot be read: {exc}', '')
    if lost is None or not realtime:
        text = missing_text(missing, steps)
        return BagCheck(f'the bag {text}' if text else '', '')
    unpublished = {t: n - lost[t] for t, n in missing.items()}
    text = missing_text(unpublished, steps)
    note = (f'the nodes skipped steps in real time: the bag {text}, none of them '
            'published (the bag holds every published sample)') if text else ''
    lost_parts = [f'{n} on {t}' for t, n in sorted(lost.items()) if n > 0]
    return BagCheck('the recording lost published samples: ' + ', '.join(lost_parts)
                    if lost_parts else '', note)
