"""Gain files (``eha sim/run --gains NAME|FILE``, written by ``eha tune``).

A gain file is YAML::

    name: tuned
    description: how the gains were found
    common: {k1: 50.0}              # optional: every controller
    controllers:                    # optional: per controller (wins over common)
      proposed: {k3: 60.0}

Fields are those of :class:`eha_controller.gains.ControllerGains`; fields a file does not give
keep the Section 4.1 defaults. ``NAME`` is a shipped set: ``config/gains_NAME.yaml``
(``paper``, ``tuned``). ``default`` is the Section 4.1 set itself.
"""

import dataclasses
from pathlib import Path

import yaml
from eha_controller.gains import ControllerGains


def path_of(name_or_path):
    p = Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') or p.exists():
        return p
    from eha_bringup.system import config_dir
    return Path(config_dir()) / f'gains_{name_or_path}.yaml'


def read(name_or_path):
    """The gain file's data (dict); ValueError if it is missing or malformed."""
    if name_or_path in (None, 'default'):
        return {'name': 'default', 'common': {}, 'controllers': {}}
    p = path_of(name_or_path)
    if not p.is_file():
        raise ValueError(f'gain file {p} not found')
    data = yaml.safe_load(p.read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f'gain file {p}: expected a mapping')
    fields = {f.name for f in dataclasses.fields(ControllerGains)}
    for part in [data.get('common') or {}, *(data.get('controllers') or {}).values()]:
        unknown = set(part) - fields
        if unknown:
            raise ValueError(f'gain file {p}: unknown gains {sorted(unknown)}')
    return data


def load(name_or_path, controller, base=None):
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


def write(path, name, description, controllers, common=None):
    data = {'name': name, 'description': description, 'common': dict(common or {}),
            'controllers': {c: dict(v) for c, v in controllers.items()}}
    Path(path).write_text('# Written by `eha tune`; see docs/paper-mapping.md section 9.\n'
                          + yaml.safe_dump(data, sort_keys=False))
    return path
