"""The YAML documents of the project's files, read safely (no ROS): the parameter and
config files, the scenario files, monitor.yaml, a bag's metadata.yaml and params.yaml,
``--set`` values.

Parsed by libyaml's safe loader where PyYAML was built with it (the same documents, 5-10x
faster: monitor.yaml 39 -> 4.5 ms, a gain file 5.5 -> 0.4 ms, on every command's start),
else by PyYAML's own safe loader; plain data only either way. A malformed document raises
``Error`` (PyYAML's ``yaml.YAMLError``).
"""

from pathlib import Path
from typing import Any

import yaml

Error = yaml.YAMLError
_SAFE_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def parse(text: str) -> Any:
    """The YAML document of ``text`` (plain data)."""
    return yaml.load(text, Loader=_SAFE_LOADER)  # noqa: S506 - a safe loader (above)


def read(path: str | Path) -> Any:
    """The YAML document of the file ``path`` (plain data)."""
    return parse(Path(path).read_text())
