"""The chain's application-level defences, pure parts: signed samples and stamp windows."""

import os

import pytest
from eha_common.step_sync import StepSync

from eha_common import topics as T

KEY = bytes(range(16))


@pytest.mark.parametrize('topic', [t for t in T.SAMPLED_TOPICS if t != T.STATE])
def test_signed_vector_round_trips_and_foreign_ones_are_refused(topic):
    n = len(T.LAYOUTS[topic])
    data = T.encode_vector(topic, 1.25, tuple(float(i) for i in range(n)), KEY)
    assert T.decode_vector(topic, data, KEY) == (1_250_000_000, tuple(float(i) for i in range(n)))
    assert T.verify(topic, data, KEY)
    # unsigned, signed with another key, signed for another topic, one value changed
    with pytest.raises(T.ForeignSample):
        T.decode_vector(topic, T.encode_vector(topic, 1.25, (0.0,) * n), KEY)
    with pytest.raises(T.ForeignSample):
        T.decode_vector(topic, T.encode_vector(topic, 1.25, (0.0,) * n, os.urandom(16)), KEY)
    tampered = bytearray(data)
    tampered[-1] ^= 0x01
    with pytest.raises(T.ForeignSample):
        T.decode_vector(topic, bytes(tampered), KEY)
    assert not T.verify(topic, bytes(tampered), KEY)
    # without a key nothing is checked (and the unsigned sample decodes)
    assert T.decode_vector(topic, T.encode_vector(topic, 1.25, (0.0,) * n))[0] == 1_250_000_000


def test_signed_state_and_a_tag_bound_to_its_topic():
    data = T.encode_state(0.002, 0.01, -0.02, 30.0, key=KEY)
    assert T.decode_state(data, KEY) == (2_000_000, (0.01, -0.02, 30.0))
    with pytest.raises(T.ForeignSample):
        T.decode_state(T.encode_state(0.002, 0.01, -0.02, 30.0), KEY)
    # the same bytes presented on another topic with the same layout do not verify
    s1 = T.encode_vector(T.SIGMA1, 0.5, (3.0,), KEY)
    with pytest.raises(T.ForeignSample):
        T.decode_vector(T.SIGMA2, s1, KEY)


#: sha256 (first 16 bytes) of each topic's signed sample below, as the codec wrote it before
#: it was fused into one call per message (issue #8): bags recorded before and after agree
KNOWN_SAMPLES = {
    T.STATE: '65a435701c550fc5582706d08d8a01e6',
    T.REFERENCE: '1c7b6ed7df82e5b98ddd416b8b100ad6',
    # issue #19 appended the truth field end_stop (one more value in the layout)
    T.TRUTH: '071deceabfa3a08cb559bce9057ec2f8',
    T.SIGMA1: 'f395ebd206221896bce55f357ba64b61',
    T.SIGMA2: 'e56e7086f36e8475e3b6803ef5f65302',
    T.DESIRED_FORCE: 'c3c0180a07f045e825bae216d486ebe6',
    T.COMMAND: 'b7ad5f3f128c0651a21cb3a9d29d25c0',
    T.ALARM: 'ac362dbb678a5e1d30b2d14f13a7c4b6',
}


@pytest.mark.parametrize('topic', T.SAMPLED_TOPICS)
def test_signed_samples_are_byte_for_byte_the_known_ones(topic):
    import hashlib
    values = tuple(0.5 * i - 1.0 for i in range(len(T.FIELDS[topic])))
    data = T.encode_at(topic, 3_000_001_000, values, KEY)
    assert hashlib.sha256(data).hexdigest()[:32] == KNOWN_SAMPLES[topic]
    assert T.codec(topic).unpack(data, KEY) == (3_000_001_000, values)
    assert T.verify(topic, data, KEY)


def test_run_key_parsing():
    assert T.run_key('') is None
    assert T.run_key('00' * 16) == bytes(16)
    with pytest.raises(ValueError, match='hexadecimal'):
        T.run_key('xyz')
    with pytest.raises(ValueError, match='16 to 64 bytes'):
        T.run_key('00')


def test_lockstep_window_refuses_far_future_stamps_and_counts_them():
    sync = StepSync({'u': 1}, lockstep=True, window=50)
    assert sync.add_state(0, (0.0, 0.0, 0.0))
    assert not sync.add_state(640, (1e300, 0.0, 0.0))          # 640 steps ahead: refused
    assert not sync.add_input('u', 700, (10.0,))
    assert sync.stats.rejected_stamps == 2
    [(k, _, prev)] = sync.pop_ready()
    assert k == 0 and prev == {'u': (0.0,)}
    # the poisoned step never appears when its step comes
    for k in range(1, 641):
        sync.add_input('u', k - 1, (0.5,))
        sync.add_state(k, (0.0, 0.0, 0.0))
        assert [s[0] for s in sync.pop_ready()] == [k]
    assert sync.next_step == 641


def test_realtime_window_follows_the_wall_clock_and_tolerates_stalls():
    sync = StepSync({'u': 1}, lockstep=False, window=10, ts=1e-3)
    assert sync.add_state(0, (0.0,) * 3, now=100.0)
    sync.pop_ready()
    # one state stamped 100000 s ahead: refused; the chain does not freeze
    assert not sync.add_state(100_000_000, (0.0,) * 3, now=100.001)
    assert sync.add_state(1, (0.0,) * 3, now=100.001)
    assert [s[0] for s in sync.pop_ready()] == [1]
    # a node stalled for 2 s accepts the plant's step 2001 (the wall clock moved on) ...
    assert sync.add_state(2001, (0.0,) * 3, now=102.001)
    assert [s[0] for s in sync.pop_ready()] == [2001]
    # ... but nothing further ahead than the clock allows
    assert not sync.add_state(2100, (0.0,) * 3, now=102.002)
    assert not sync.add_input('u', 5000, (1.0,))
    assert sync.stats.rejected_stamps == 3


def test_realtime_ages_of_inputs():
    sync = StepSync({'u': 1}, lockstep=False, ts=1e-3)
    sync.add_input('u', 0, (1.0,))
    sync.add_state(1, (0.0,) * 3, now=0.0)
    sync.pop_ready()
    assert sync.ages == {'u': 0}
    sync.add_state(5, (0.0,) * 3, now=0.004)
    sync.pop_ready()
    assert sync.ages == {'u': 4}            # u of step 0 used at step 5: 4 periods old


def test_the_valve_clamps_a_huge_command_and_counts_it():
    from eha_bringup.engine import block_values
    from eha_bringup.scenarios import get_scenario

    from eha_common import blocks
    values = block_values('proposed', get_scenario('vfs', 'case1'))['plant']
    a, b = (blocks.PLANT.make_core(values, 1e-3) for _ in range(2))
    assert a.advance(1e300) == 10.0 and a.clamped == 1
    assert b.advance(10.0) == 10.0 and b.clamped == 0
    assert a.plant.state == b.plant.state               # exactly the saturated valve
    assert a.advance(-1e300) == -10.0 and a.clamped == 2
    with pytest.raises(ValueError, match='finite'):
        a.advance(float('nan'))


def test_duplicate_commands_count_once():
    from eha_common.timing_stats import TimingStats
    ts = TimingStats(1e-3)
    ts.start(0.0)
    for k in range(4):
        ts.published(k, k * 1e-3)
        for _ in range(3):                              # every command arrives three times
            ts.command(k, k, k * 1e-3 + 2e-4)
    s = ts.summary(0.004)
    assert s['steps'] == 4 and s['late_commands'] == 0


def test_realtime_window_is_not_pulled_back_by_a_state_taken_late_from_a_backlog():
    """A node that stalls takes an old state from its backlog late; the plant's later states
    (on its wall-clock schedule) stay inside the window (anchored on that late state, every
    later state was refused and the node stopped for good)."""
    sync = StepSync({'u': 1}, lockstep=False, window=200, ts=1e-3)
    for k in range(100):
        assert sync.add_state(k, (0.0,) * 3, now=10.0 + k * 1e-3)
        sync.pop_ready()
    # 250 ms stall: state 100 is taken at 10.35 s, when the plant is at step 350
    assert sync.add_state(100, (0.0,) * 3, now=10.35)
    sync.pop_ready()
    for k in range(351, 1000):
        assert sync.add_state(k, (0.0,) * 3, now=10.0 + k * 1e-3 + 1e-4)
        assert [s[0] for s in sync.pop_ready()] == [k]
    assert sync.stats.rejected_stamps == 0


def test_a_writer_whose_node_name_stays_unknown_is_reported_as_foreign():
    """A second writer on a chain topic whose participant never names its node (a plain DDS
    writer, or a loaded machine) is waited for UNNAMED_CHECKS checks, then reported."""
    from types import SimpleNamespace

    from eha_common import guard

    class Node(guard.ChainGuard):
        def __init__(self):
            self.errors = []
            self.writers = ['plant', guard.UNKNOWN_NODE]

        def create_timer(self, period, callback):
            pass

        def count_publishers(self, topic):
            return len(self.writers)

        def get_publishers_info_by_topic(self, topic):
            return [SimpleNamespace(node_name=n) for n in self.writers]

        def get_logger(self):
            return SimpleNamespace(error=self.errors.append, warn=self.errors.append)

    node = Node()
    node.guard_init(['/eha/state'])
    node.writers = [guard.UNKNOWN_NODE]          # the only writer, not named yet: waited for
    for _ in range(3 * guard.UNNAMED_CHECKS):
        node._check_writers()
    assert not node.touched and not node.errors
    node.writers = ['plant', guard.UNKNOWN_NODE]
    for _ in range(guard.UNNAMED_CHECKS - 1):
        node._check_writers()
    assert not node.touched and not node.errors
    node._check_writers()
    assert node.touched
    assert node.foreign_writers == {'/eha/state': [guard.UNNAMED]}
    assert 'foreign writer on /eha/state: ' + guard.UNNAMED in node.errors[0]
    # named at a later check: the report follows the name
    node.writers = ['plant', 'intruder']
    node._check_writers()
    assert node.foreign_writers == {'/eha/state': ['intruder']}
