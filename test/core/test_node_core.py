"""The pure parts behind the nodes: CDR coding, step matching, timing statistics."""

import math
import random

import pytest
from eha_common.step_sync import StepSync
from eha_common.timing_stats import TimingStats
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from eha_common import cdr, qos
from eha_common import topics as node_io


@pytest.mark.parametrize('topic', sorted(node_io.LAYOUTS))
def test_vector_coding_agrees_with_rclpy_both_ways(topic):
    rng = random.Random(topic)
    for _ in range(20):
        values = [rng.uniform(-1e7, 1e7) for _ in node_io.LAYOUTS[topic]]
        t = rng.randrange(0, 10 ** 7) * 1e-3
        msg = qos.vector_msg(topic, t, values)
        ns, got = node_io.decode_vector(topic, serialize_message(msg))   # rclpy -> ours
        assert got == tuple(values) and ns == round(t * 1e9)
        back = deserialize_message(node_io.encode_vector(topic, t, values), JointState)
        assert list(back.name) == list(node_io.LAYOUTS[topic])          # ours -> rclpy
        assert list(back.position) == values and not back.velocity and not back.effort
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == \
            (msg.header.stamp.sec, msg.header.stamp.nanosec)


def test_state_coding_agrees_with_rclpy_both_ways():
    msg = qos.state_msg(12.345, 0.0123, -0.0456, 789.0)
    ns, (z, v, f) = node_io.decode_state(serialize_message(msg))
    assert (ns, z, v, f) == (12_345_000_000, 0.0123, -0.0456, 789.0)
    back = deserialize_message(node_io.encode_state(12.345, 0.0123, -0.0456, 789.0), JointState)
    assert list(back.name) == ['piston'] and list(back.position) == [0.0123]
    assert list(back.velocity) == [-0.0456] and list(back.effort) == [789.0]


def test_bad_messages_are_refused_with_a_reason():
    good = node_io.encode_vector(node_io.COMMAND, 0.0, (1.0, 2.0, 3.0, 4.0))
    with pytest.raises(node_io.BadMessage, match='malformed'):
        node_io.decode_vector(node_io.COMMAND, good[:30])
    with pytest.raises(node_io.BadMessage, match='expects names'):
        node_io.decode_vector(node_io.SIGMA1, good)
    nan = node_io.encode_vector(node_io.COMMAND, 0.0, (math.nan, 0.0, 0.0, 0.0))
    with pytest.raises(node_io.BadMessage, match='non-finite'):
        node_io.decode_vector(node_io.COMMAND, nan)
    with pytest.raises(node_io.BadMessage, match='non-finite'):
        node_io.decode_state(node_io.encode_state(0.0, math.inf, 0.0, 0.0))
    with pytest.raises(node_io.BadMessage):
        node_io.decode_state(good)
    with pytest.raises(ValueError):
        cdr.decode(b'\x01\x00\x00\x00' + bytes(40))


def test_lockstep_sync_pairs_step_k_with_inputs_of_k_minus_1_in_any_arrival_order():
    sync = StepSync({'a': 1, 'b': 2}, lockstep=True)
    sync.add_state(0, 's0')
    out = sync.pop_ready()
    assert out == [(0, 's0', {'a': (0.0,), 'b': (0.0, 0.0)})]   # step -1 values are zeros
    sync.add_state(1, 's1')
    assert sync.pop_ready() == []                               # inputs of step 0 missing
    sync.add_input('b', 0, (2.0, 3.0))
    assert sync.pop_ready() == []
    sync.add_state(2, 's2')                                      # a later state first
    sync.add_input('a', 1, (9.0,))                               # an input of step 1 early
    sync.add_input('a', 0, (1.0,))
    assert sync.pop_ready() == [(1, 's1', {'a': (1.0,), 'b': (2.0, 3.0)})]
    sync.add_input('b', 1, (4.0, 5.0))
    assert sync.pop_ready() == [(2, 's2', {'a': (9.0,), 'b': (4.0, 5.0)})]
    sync.add_input('a', 0, (7.0,))                               # too late: ignored
    assert sync.stats.late_inputs == 1 and sync.stats.released == 3


def test_realtime_sync_uses_the_newest_state_and_counts_stale_inputs():
    sync = StepSync({'a': 1}, lockstep=False)
    sync.add_state(0, 's0')
    assert sync.pop_ready() == [(0, 's0', {'a': (0.0,)})]
    sync.add_input('a', 0, (1.0,))
    sync.add_state(1, 's1')
    sync.add_state(2, 's2')
    assert sync.pop_ready() == [(2, 's2', {'a': (1.0,)})]      # s1 skipped, a is stale
    assert sync.stats.skipped_states == 1 and sync.stats.stale_inputs == 1


def test_timing_stats_on_time_late_and_missed():
    ts = TimingStats(1e-3)
    ts.start(0.0)
    ts.published(0, 0.0)
    ts.command(0, 0, 0.0004)           # step 0 answered before its tick: on time
    ts.tick(1, 0.0010, 0.0010)
    ts.published(1, 0.0010)
    ts.tick(2, 0.0021, 0.0020)         # no command for step 1: missed
    ts.command(1, 2, 0.0022)           # ...and it came late
    s = ts.summary(0.0021)
    assert (s['steps'], s['late_commands'], s['missed_commands']) == (2, 1, 1)
    assert s['on_time_fraction'] == 0.5
    assert s['latency_p50_us'] == pytest.approx(800.0)
    assert s['period_jitter_p99_us'] == pytest.approx(99.0, abs=1.0)


def test_timing_quantiles_fixed_memory_and_close_to_numpy():
    import numpy as np
    from eha_common.timing_stats import Quantiles
    rng = np.random.default_rng(3)
    values = rng.lognormal(np.log(300e-6), 0.5, 200_000)
    q = Quantiles()
    for v in values[:Quantiles.EXACT]:
        q.add(v)
    assert q.percentile(99) == np.percentile(values[:Quantiles.EXACT], 99)   # exact so far
    for v in values[Quantiles.EXACT:]:
        q.add(v)
    assert q._values is None and q._hist.size == q._bins                    # folded, fixed
    for p in (50, 99, 99.9):
        assert q.percentile(p) == pytest.approx(np.percentile(values, p), rel=0.006)
    assert (q.count, q.max, q.min) == (values.size, values.max(), values.min())
    assert math.isnan(Quantiles().percentile(50))


def test_realtime_sync_off_the_critical_path_releases_every_state_in_order():
    """every_state (the fault monitor): a backlog is stepped through, none skipped, each
    state with the input of step k-1 while it is held."""
    sync = StepSync({'a': 1}, lockstep=False, every_state=True, window=10)
    sync.add_state(0, 's0')
    assert sync.pop_ready() == [(0, 's0', {'a': (0.0,)})]
    for k in range(1, 4):
        sync.add_input('a', k - 1, (float(k - 1),))
        sync.add_state(k, f's{k}')
    assert sync.pop_ready() == [(k, f's{k}', {'a': (float(k - 1),)}) for k in range(1, 4)]
    assert sync.stats.skipped_states == 0 and sync.stats.stale_inputs == 0
    sync.add_state(5, 's5')          # the input of step 4 never came: the latest older one
    assert sync.pop_ready() == [(5, 's5', {'a': (2.0,)})]
    assert sync.stats.stale_inputs == 1 and sync.ages['a'] == 2
    for k in range(6, 200):          # the buffer of recent inputs stays bounded
        sync.add_input('a', k, (0.0,))
    assert len(sync._recent['a']) <= 20
