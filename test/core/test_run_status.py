"""The structured status of a run's processes (issue 22: no regex scraping of child logs):
eha_common.status's JSON lines on a pipe of each process's own (eha_bringup.child), what the
bringup makes of them (eha_bringup.bringup.RunWatch) and the progress line they draw
(eha_bringup.console.ProgressLine)."""

import io
import os
import sys

import pytest
from eha_bringup.bringup import RunWatch
from eha_bringup.child import ChildProcess
from eha_bringup.console import LogEcho, ProgressLine

from eha_common import blocks
from eha_common import status as node_status


def test_a_status_line_round_trips_and_nothing_else_is_one():
    line = node_status.encode('plant', node_status.PROGRESS, t=1.25, speed=3.5)
    assert line.endswith(b'\n') and line.count(b'\n') == 1
    assert node_status.decode(line) == ('plant', 'progress', {'t': 1.25, 'speed': 3.5})
    for other in ('[INFO] [1.0] [plant]: progress: t = 1.000 s, (2.00x real time)',
                  '[ERROR] [1.0] [recorder]: recording stopped: disk full', '', '{',
                  '[1, 2]', '{"node": "plant"}', '{"node": "plant", "event": "nope"}',
                  '{"node": 3, "event": "progress"}'):
        assert node_status.decode(other) is None, other
    with pytest.raises(ValueError):
        node_status.encode('plant', 'nope')


def test_report_writes_to_the_pipe_it_is_given_and_never_raises(monkeypatch):
    monkeypatch.delenv(node_status.FD_ENV, raising=False)
    assert not node_status.report('plant', node_status.COMPLETE, t=2.0, speed=1.0)
    r, w = os.pipe()
    monkeypatch.setenv(node_status.FD_ENV, str(w))
    assert node_status.report('recorder', node_status.RECORDING_STOPPED, error='disk full')
    os.close(w)
    with os.fdopen(r, 'rb') as f:
        assert node_status.decode(f.readline()) == ('recorder', 'recording_stopped',
                                                    {'error': 'disk full'})
    # the write end is gone now (a bringup that went away): no exception, False
    assert not node_status.report('plant', node_status.PROGRESS, t=1.0, speed=1.0)
    monkeypatch.setenv(node_status.FD_ENV, 'not a number')
    assert not node_status.report('plant', node_status.PROGRESS, t=1.0, speed=1.0)


def test_a_child_reports_through_its_own_pipe_not_its_log(tmp_path):
    """The events a child reports reach on_status; its output reaches the log and on_line
    only, and a log line that looks like progress is no event."""
    child = ('import sys\n'
             'from eha_common import status\n'
             'print("[INFO] [1.0] [plant]: progress: t = 9.000 s, (9.00x real time)")\n'
             'sys.stdout.flush()\n'
             'status.report("plant", status.PROGRESS, t=0.5, speed=2.0)\n'
             'status.report("plant", status.COMPLETE, t=1.5, speed=2.5)\n')
    events, lines = [], []
    proc = ChildProcess(blocks.PLANT, [sys.executable, '-c', child], dict(os.environ),
                        tmp_path / 'plant.log', on_line=lines.append, on_status=events.append)
    assert proc.wait(60.0) == 0, proc.tail()
    assert events == [('plant', 'progress', {'t': 0.5, 'speed': 2.0}),
                      ('plant', 'complete', {'t': 1.5, 'speed': 2.5})]
    assert lines == ['[INFO] [1.0] [plant]: progress: t = 9.000 s, (9.00x real time)\n']
    assert (tmp_path / 'plant.log').read_text() == lines[0]
    assert node_status.FD_ENV not in os.environ      # the parent's environment is unchanged


def test_the_run_watch_takes_progress_from_the_plant_and_the_first_recorder_failure():
    out = io.StringIO()
    line = ProgressLine(out, 'bag', duration=2.0, clock=lambda: 100.0)
    watch = RunWatch(line, LogEcho(out, 1.0, before_write=line.clear))
    watch.on_line('system', '[ERROR] [1.0] [recorder]: recording stopped: looks like one\n')
    assert watch.recorder_error is None          # a log line is echoed, not parsed
    watch.on_status(node_status.Status('plant', 'progress', {'t': 1.5, 'speed': 2.0}))
    watch.on_status(node_status.Status('force_loop', 'progress', {'t': 9.0, 'speed': 9.0}))
    watch.on_status(node_status.Status('recorder', 'recording_stopped', {'error': ' full '}))
    watch.on_status(node_status.Status('recorder', 'recording_stopped', {'error': 'later'}))
    watch.on_status(node_status.Status('plant', 'complete', {'t': 2.0, 'speed': 2.25}))
    assert (line.sim, line.speed, watch.recorder_error) == (2.0, 2.25, 'full')
    # not a terminal: one line per LINE_PERIOD, the format eha run has always printed
    assert out.getvalue().splitlines() == [
        '[ERROR] [1.0] [recorder]: recording stopped: looks like one',
        'bag: sim   1.50 / 2 s, 2.00x real time']


def test_the_progress_line_is_redrawn_in_place_on_a_terminal():
    class Tty(io.StringIO):
        def isatty(self):
            return True
    out = Tty()
    line = ProgressLine(out, 'b', duration=30.0)
    line.update(1.0, 3.0)
    line.update(2.0, 3.0)
    line.clear()
    line.clear()                                  # nothing drawn any more: nothing written
    line.end()
    assert out.getvalue() == ('\rb: sim   1.00 / 30 s, 3.00x real time   '
                              '\rb: sim   2.00 / 30 s, 3.00x real time   \r\033[K\n')
    quiet = Tty()
    hidden = ProgressLine(quiet, 'b', duration=30.0, show=False)
    hidden.update(1.0, 3.0)
    hidden.end()
    assert quiet.getvalue() == '' and hidden.sim == 1.0
