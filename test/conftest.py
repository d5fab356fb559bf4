"""Fixtures of the whole suite."""

import pytest


@pytest.fixture(scope='session', autouse=True)
def no_stale_dds_shared_memory():
    """At the end of the session, remove the Fast DDS /dev/shm files that appeared during it
    and that no process uses any more: what the tests' SIGKILLed nodes leave behind (a node
    that exits cleanly removes its own; files of live processes are never touched)."""
    from eha_bringup.bringup import dds_shm_files, remove_stale_shm
    before = dds_shm_files()
    yield
    remove_stale_shm(before)


@pytest.fixture
def write_malformed_bag():
    """Factory: ``write(path, *more)`` writes a bag at ``path`` of 5 well-formed samples of
    every sampled topic, then a state message at k = 9 whose CDR is cut short, then ``more``
    ((topic, k, CDR bytes) each), and closes it."""
    from eha_analysis import bag_writer
    from eha_common import topics as T

    def write(path, *more):
        w = bag_writer.BagWriter(path, {t: T.TOPIC_TYPES[t] for t in T.SAMPLED_TOPICS})
        for k in range(5):
            for topic in T.SAMPLED_TOPICS:
                data = T.encode_state(k * 1e-3, 0, 0, 0) if topic == T.STATE else \
                    T.encode_vector(topic, k * 1e-3, [0.0] * len(T.LAYOUTS[topic]))
                w.write(w.connections[topic], k, data)
        w.write(w.connections[T.STATE], 9, b'\x00\x01\x00\x00\x07\x00\x00\x00\xff\xff')
        for topic, k, data in more:
            w.write(w.connections[topic], k, data)
        w.close()

    return write
