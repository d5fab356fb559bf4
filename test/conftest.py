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
