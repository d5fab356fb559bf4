"""How the bringup schedules each process (eha_bringup.scheduling): derived from the block
table, applied before exec so that every thread inherits it."""

import os
import subprocess
import sys

import pytest
from eha_bringup.bringup import PROCESS_SPECS as SPECS

from eha_bringup import scheduling
from eha_common import blocks

CHAIN = {'plant', 'position_loop', 'force_loop'}


def test_real_time_is_fifo_at_the_block_priorities_unpinned():
    plan = scheduling.plan('realtime', 'processes', SPECS, cpus=(0, 1))
    assert plan == scheduling.plan('realtime', 'composed', SPECS, cpus=(0, 1))
    for spec in SPECS:
        assert plan[spec.name] == scheduling.Sched(priority=spec.priority), spec.name
    assert plan['plant'].priority == 60 and plan['fault_monitor'].priority == 40


def test_lockstep_processes_on_two_cpus_pins_the_chain_to_one_and_the_rest_to_the_other():
    plan = scheduling.plan('lockstep', 'processes', SPECS, cpus=(3, 5))
    for spec in SPECS:
        s = plan[spec.name]
        assert s.batch and s.priority == 0, spec.name
    assert {n for n, s in plan.items() if s.cpus == (3,)} == CHAIN
    rest = {b.name for b in (*blocks.BLOCKS, blocks.RECORDER)} - CHAIN
    assert rest <= {n for n, s in plan.items() if s.cpus == (5,)}


def test_more_cpus_split_in_halves_and_one_cpu_is_not_pinned():
    plan = scheduling.plan('lockstep', 'processes', SPECS, cpus=(0, 1, 2, 3, 4))
    assert plan['plant'].cpus == (0, 1) and plan['recorder'].cpus == (2, 3, 4)
    single = scheduling.plan('lockstep', 'processes', SPECS, cpus=(7,))
    assert all(s.batch and s.cpus is None for s in single.values())
    assert scheduling.cpu_groups([1]) is None


def test_composed_lockstep_and_normal_leave_the_os_defaults():
    assert scheduling.plan('lockstep', 'composed', SPECS, cpus=(0, 1)) == {}
    for mode in ('lockstep', 'realtime'):
        for layout in ('composed', 'processes'):
            assert scheduling.plan(mode, layout, SPECS, 'normal', cpus=(0, 1)) == {}


def test_unknown_choice_is_refused():
    with pytest.raises(ValueError, match='unknown scheduling'):
        scheduling.plan('lockstep', 'processes', SPECS, 'fast')


def test_describe():
    assert scheduling.Sched(batch=True, cpus=(0,)).describe() == 'SCHED_BATCH on CPU 0'
    assert scheduling.Sched(priority=45).describe() == 'SCHED_FIFO 45'
    assert scheduling.Sched().describe() == 'normal'


PROBE = ('import os, threading\n'
         't = threading.Thread(target=lambda: print(sorted(os.sched_getaffinity(0)), '
         'os.sched_getscheduler(0)))\n'
         't.start(); t.join()\n')


def test_apply_reaches_the_child_and_the_threads_it_starts():
    allowed = sorted(os.sched_getaffinity(0))
    sched = scheduling.Sched(batch=True, cpus=(allowed[-1],))
    out = subprocess.run([sys.executable, '-c', PROBE], preexec_fn=sched.apply,
                         capture_output=True, text=True, check=True, timeout=60).stdout
    assert out.split('\n')[-2] == f'[{allowed[-1]}] {os.SCHED_BATCH}'


def test_a_refused_setting_is_skipped():
    # a CPU outside the allowed set cannot be had: the child runs where it may, still batch
    allowed = sorted(os.sched_getaffinity(0))
    sched = scheduling.Sched(batch=True, cpus=(max(allowed) + 64,))
    out = subprocess.run([sys.executable, '-c', PROBE], preexec_fn=sched.apply,
                         capture_output=True, text=True, check=True, timeout=60).stdout
    assert out.split('\n')[-2] == f'{allowed} {os.SCHED_BATCH}'


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_a_spooling_recorder_runs_on_what_the_chain_leaves(mode):
    plain = scheduling.plan(mode, 'processes', SPECS, cpus=(0, 1))
    plan = scheduling.plan(mode, 'processes', SPECS, cpus=(0, 1), spool=True)
    assert plan['recorder'] == scheduling.SPOOL_RECORDER
    assert plan['recorder'].priority == 0 and plan['recorder'].nice == 19
    assert plan['recorder'].cpus is None
    assert {n: s for n, s in plan.items() if n != 'recorder'} == \
        {n: s for n, s in plain.items() if n != 'recorder'}
    assert scheduling.SPOOL_RECORDER.describe() == 'SCHED_BATCH nice +19'
    out = subprocess.run([sys.executable, '-c', 'import os; print(os.nice(0))'],
                         preexec_fn=scheduling.SPOOL_RECORDER.apply, capture_output=True,
                         text=True, check=True, timeout=60).stdout
    assert int(out) == min(19, os.nice(0) + 19)
