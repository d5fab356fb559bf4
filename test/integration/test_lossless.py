"""Lockstep recording is lossless by construction: a recorder frozen (SIGSTOP) for longer
than any writer history could hold makes the plant wait (it never runs more than
qos.RECORDER_WINDOW steps ahead of the recorder's acknowledgement); after SIGCONT the run
completes and the finalised bag holds every sample of every sampled topic. With spools (the
processes layout as ``eha run`` records it, eha_common.spool) nothing waits for the frozen
recorder, and the bag is complete all the same.

Processes layout only: in the composed layout the recorder shares the one process with the
blocks, so freezing it would freeze the whole system.
"""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from eha_analysis.bag import lost_samples, missing_samples
from system_runs import exit_report, run_system

from eha_common import qos
from eha_common import topics as T

DURATION = 5.0
TS = 1e-3
STEPS = int(round(DURATION / TS))
#: the recorder stays stopped longer than the writers' 2 s history at 1 kHz and the
#: recorder readers' slack: only the back-pressure can keep every sample
STOP_SECONDS = 7.0
#: stop the recorder once the plant reports this much sim time
STOP_AT = 0.8


def _stop_recorder(sysm, state, seen):
    """SIGSTOP the live recorder once the plant reports STOP_AT of sim time, noting in
    ``seen`` its 'pid', the plant's 't_at_stop' and the wall time 'stopped_at'; True when
    this call stopped it (once per run)."""
    rec = sysm.recorder
    if seen['stopped_at'] is not None or state['t'] < STOP_AT or not rec.alive():
        return False
    seen['pid'] = rec.popen.pid
    seen['t_at_stop'] = state['t']
    seen['stopped_at'] = time.monotonic()
    os.kill(rec.popen.pid, signal.SIGSTOP)
    return True


def _stopped_long_enough(seen):
    """The recorder was stopped STOP_SECONDS of wall time ago or more."""
    return seen['stopped_at'] is not None and \
        time.monotonic() - seen['stopped_at'] >= STOP_SECONDS


@pytest.fixture
def cpu_hogs(request):
    """``n`` busy-looping processes competing for the two cores, killed at the end."""
    procs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'],
                              start_new_session=True) for _ in range(request.param)]
    yield len(procs)
    for p in procs:
        p.kill()
        p.wait(10)


@pytest.mark.parametrize('cpu_hogs', [0, 2], indirect=True, ids=['idle', 'two-cpu-hogs'])
def test_a_recorder_stopped_for_7_s_loses_no_sample(tmp_path, cpu_hogs):
    bag = tmp_path / 'stopped'
    seen = {'stopped_at': None, 't_at_stop': None, 'plant_t_at_cont': None, 'pid': None}

    def during(sysm, state):
        if not _stop_recorder(sysm, state, seen) and seen['plant_t_at_cont'] is None and \
                _stopped_long_enough(seen):
            seen['plant_t_at_cont'] = state['t']
            os.kill(sysm.recorder.popen.pid, signal.SIGCONT)

    try:
        sysm, codes = run_system('proposed', 'vfs', 'case1', layout='processes',
                                 duration=DURATION, bag_path=bag, log_dir=tmp_path / 'logs',
                                 during=during, spool=False)
    finally:
        # whatever happened: never leave a stopped process behind (run_system has stopped
        # or killed it; SIGCONT to a reaped pid would be harmless but is skipped)
        pid = seen['pid']
        if pid is not None and seen['plant_t_at_cont'] is None:
            try:
                os.kill(pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
    logs = {n: p.tail() for n, p in [*sysm.procs.items(), ('recorder', sysm.recorder)]}
    assert seen['stopped_at'] is not None, ('the run ended before the recorder was stopped',
                                            codes, logs)
    assert seen['plant_t_at_cont'] is not None, 'the run ended while the recorder was stopped'
    assert all(c == 0 for c in codes.values()), exit_report(sysm, codes)
    assert set(codes) >= {'plant', 'recorder'}
    assert not sysm.warning, sysm.warning
    # the plant waited for the frozen recorder: within 7 s it advanced at most the window
    # (the stop follows a progress line within 0.1 s: allow 0.5 s of sim time for it)
    window = qos.RECORDER_WINDOW * TS
    advanced = seen['plant_t_at_cont'] - seen['t_at_stop']
    assert advanced <= window + 0.5, (advanced, seen)
    assert seen['plant_t_at_cont'] < DURATION - 0.5, seen
    missing = missing_samples(bag, STEPS)
    assert set(missing) >= set(T.SAMPLED_TOPICS), missing
    assert all(n == 0 for n in missing.values()), missing


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_with_spools_a_recorder_stopped_for_7_s_holds_nothing_back_and_loses_no_sample(
        tmp_path, mode):
    bag = tmp_path / 'spooled'
    seen = {'stopped_at': None, 'pid': None}
    timer = []

    def during(sysm, state):
        if _stop_recorder(sysm, state, seen):
            t = threading.Timer(STOP_SECONDS, os.kill, (seen['pid'], signal.SIGCONT))
            t.start()
            timer.append(t)
        elif 'resumed' not in seen and _stopped_long_enough(seen):
            seen['resumed'] = state['t']
    # lockstep at most 2x (so the plant is still running when the recorder resumes)
    overrides = {'lockstep.max_speed': 2.0} if mode == 'lockstep' else None
    try:
        sysm, codes = run_system('proposed', 'vfs', 'case1', layout='processes', mode=mode,
                                 duration=10.0, bag_path=bag, log_dir=tmp_path / 'logs',
                                 during=during, plant_overrides=overrides)
    finally:
        for t in timer:
            t.join()
    assert seen['stopped_at'] is not None, exit_report(sysm, codes)
    assert all(c == 0 for c in codes.values()), exit_report(sysm, codes)
    assert not sysm.warning, sysm.warning
    # the plant went on while the recorder was frozen, far past the lockstep recorder window
    # (0.5 s: a plant held by the recorder stops there; at load 12-16 the 2x lockstep ran at
    # 0.24x real time, 1.67 s of sim time in the 7 s)
    window_s = qos.RECORDER_WINDOW * TS
    assert seen.get('resumed', 10.0) - seen['t_at_stop'] > 2 * window_s, seen
    missing = missing_samples(bag, 10000)
    assert set(missing) >= set(T.SAMPLED_TOPICS), missing
    if mode == 'lockstep':
        assert all(n == 0 for n in missing.values()), missing
    else:
        # real time: every sample the nodes published is in the bag. The plant publishes
        # every period; a node the load starves may skip states (the monitor, at the lowest
        # priority, skipped 8654 of 10000 in a full suite with a CPU hog): never published,
        # so not a loss of the recording, and the run says so in a note
        assert missing[T.STATE] == 0, missing
        lost = lost_samples(bag)     # the bag says what was published (the spools' counts)
        assert lost is not None and set(lost) == set(T.SAMPLED_TOPICS), lost
        assert all(n == 0 for n in lost.values()), lost
    assert not list((tmp_path / 'logs' / 'spool').glob('*.spool'))   # merged, removed
