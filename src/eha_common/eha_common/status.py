"""A node's structured status for the bringup that started it (issue 22: no scraping of logs).

The bringup (eha_bringup.child) gives every process it starts a pipe of its own and names
its write end in ``EHA_STATUS_FD``; a node reports an event there as one JSON object per
line, ``{"node": ..., "event": ..., <values>}``, written with one ``os.write`` (atomic below
PIPE_BUF, so the nodes of the composed process never interleave their lines). A process
started otherwise (``ros2 run``, ``ros2 launch``) has no such variable and reports nothing;
its logs are unchanged either way.

Events: ``progress`` and ``complete`` (the plant: ``t`` [s] of sim time, ``speed``, the
speed factor over real time), ``recording_stopped`` (the recorder: ``error``, the cause).
"""

import json
import os
from typing import NamedTuple

#: the environment variable that names the status pipe's write end (a file descriptor)
FD_ENV = 'EHA_STATUS_FD'

PROGRESS = 'progress'
COMPLETE = 'complete'
RECORDING_STOPPED = 'recording_stopped'
EVENTS = (PROGRESS, COMPLETE, RECORDING_STOPPED)

#: JSON values an event carries
Value = str | int | float | bool | None


class Status(NamedTuple):
    """One event of one node."""

    node: str
    event: str
    values: dict[str, Value]


def encode(node: str, event: str, **values: Value) -> bytes:
    """The status line (UTF-8, newline-terminated) of ``event`` of ``node``."""
    if event not in EVENTS:
        raise ValueError(f'unknown status event {event!r} (one of {EVENTS})')
    return (json.dumps({'node': node, 'event': event, **values}) + '\n').encode()


def decode(line: str | bytes) -> Status | None:
    """The Status of one line, or None if it is not a status line."""
    try:
        obj = json.loads(line)
    except ValueError:
        return None
    if not isinstance(obj, dict):
        return None
    node, event = obj.pop('node', None), obj.pop('event', None)
    if not isinstance(node, str) or event not in EVENTS:
        return None
    return Status(node, str(event), obj)


def report(node: str, event: str, **values: Value) -> bool:
    """Write ``event`` to the status pipe if this process has one; True if written. Never
    raises for the pipe (a bringup that is gone: the node goes on, as its logs do)."""
    fd = os.environ.get(FD_ENV)
    if not fd:
        return False
    data = encode(node, event, **values)
    try:
        return os.write(int(fd), data) == len(data)
    except (OSError, ValueError):
        return False
