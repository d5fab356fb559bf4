"""Gain files (``eha sim/run --gains NAME|FILE``, written by ``eha tune``).

A gain file is YAML::

    name: tuned
    description: how the gains were found
    common: {k1: 50.0}              # optional: every controller
    controllers:                    # optional: per controller (wins over common)
      proposed: {k3: 60.0}

Fields are those of :class:`eha_controller.gains.ControllerGains`; fields a file does not give
keep the Section 4.1 defaults. ``NAME`` is a shipped set: ``config/gains_NAME.yaml``
(``tuned``, ``tuned_bench``). ``printed`` is the Section 4.1 set itself (``default`` is its
older name; ``None`` too, for the library's functions).

Without ``--gains`` every command uses :func:`default_name` of its profile: the set the
shared procedure (``eha tune``) tuned for it (eha_bringup.system.DEFAULT_GAINS; issue 19).
"""

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml
from eha_controller.gains import ControllerGains

from eha_bringup.system import (
    DEFAULT_GAINS,
    FALLBACK_GAINS,
    Sections,
    config_dir,
    gains_sections,
)
from eha_common import yaml_doc

#: a gain set's name (``tuned``), a gain file's path, or None (the printed set)
NameOrPath = str | Path | None

#: the names of the Section 4.1 set as printed (``--gains printed``)
PRINTED = ('printed', 'default')
#: the one line every table made with the printed set carries
PRINTED_NOTE = ('Gains: Section 4.1 as printed (--gains printed). In SI units its baselines '
                '(DBC, BSMCDO) do not beat a motionless piston on vfs; the fair comparison '
                'is the default, the sets tuned by `eha tune` for each profile.')


def is_printed(name_or_path: NameOrPath) -> bool:
    """Whether ``name_or_path`` names the Section 4.1 set (None: the library's default)."""
    return name_or_path is None or name_or_path in PRINTED


def default_name(profile: str) -> str:
    """The gain set of ``profile`` when no ``--gains`` is given (system.DEFAULT_GAINS),
    ``tuned`` where that profile's file is not shipped (yet)."""
    name = DEFAULT_GAINS.get(profile, FALLBACK_GAINS)
    return name if path_of(name).is_file() else FALLBACK_GAINS


def resolve(name_or_path: NameOrPath, profile: str) -> str | Path:
    """``--gains`` as given, or the profile's default set when it was not given (None)."""
    return default_name(profile) if name_or_path is None else name_or_path


def describe(name_or_path: NameOrPath) -> str:
    """A short label of a gain set for reports: 'printed (Section 4.1)' or its name."""
    return 'printed (Section 4.1)' if is_printed(name_or_path) else str(name_or_path)


def path_of(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') or p.exists():
        return p
    return Path(config_dir()) / f'gains_{name_or_path}.yaml'


def read(name_or_path: NameOrPath) -> dict[str, Any]:
    """The gain file's data (dict); ValueError if it is missing or malformed."""
    if is_printed(name_or_path):
        return {'name': 'printed', 'common': {}, 'controllers': {}}
    assert name_or_path is not None     # None is the printed set
    p = path_of(name_or_path)
    if not p.is_file():
        raise ValueError(f'gain file {p} not found')
    data = yaml_doc.read(p) or {}
    if not isinstance(data, dict):
        raise ValueError(f'gain file {p}: expected a mapping')
    fields = {f.name for f in dataclasses.fields(ControllerGains)}
    for part in [data.get('common') or {}, *(data.get('controllers') or {}).values()]:
        unknown = set(part) - fields
        if unknown:
            raise ValueError(f'gain file {p}: unknown gains {sorted(unknown)}')
    return data


def load(name_or_path: NameOrPath, controller: str,
         base: ControllerGains | None = None) -> ControllerGains:
    """Validated ControllerGains of ``controller`` from a gain file."""
    data = read(name_or_path)
    changes = {**(data.get('common') or {}),
               **((data.get('controllers') or {}).get(controller) or {})}
    g = base or ControllerGains()
    typed = {}
    for f in dataclasses.fields(ControllerGains):
        if f.name in changes:
            v = changes[f.name]
            typed[f.name] = float(v) if isinstance(getattr(g, f.name), float) and \
                isinstance(v, int) and not isinstance(v, bool) else v
    return g.replace(**typed)


def sections(name_or_path: NameOrPath, controller: str) -> Sections:
    """The ``gains.*`` sections of a gain file (``eha sim/run --gains``) for ``controller``."""
    return gains_sections(load(name_or_path, controller))


def write(path: str | Path, name: str, description: str,
          controllers: Mapping[str, Mapping[str, Any]],
          common: Mapping[str, Any] | None = None) -> str | Path:
    data = {'name': name, 'description': description, 'common': dict(common or {}),
            'controllers': {c: dict(v) for c, v in controllers.items()}}
    Path(path).write_text('# Written by `eha tune`; see docs/paper-mapping.md section 9.\n'
                          + yaml.safe_dump(data, sort_keys=False))
    return path
