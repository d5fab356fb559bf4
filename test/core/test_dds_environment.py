"""The DDS environment of a run (eha_bringup.system.dds_environment): what the bringup gives
every process, a user's own setting winning, and the Fast DDS profile it points to."""

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from eha_bringup.bringup import System

from eha_bringup import system

NS = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def test_the_profile_is_installed_and_sets_the_default_writers_nack_suppression():
    env = system.dds_environment()
    assert env['RMW_FASTRTPS_PUBLICATION_MODE'] == 'SYNCHRONOUS'
    path = Path(env['FASTRTPS_DEFAULT_PROFILES_FILE'])
    assert path.is_file() and path.name == system.DDS_PROFILE
    root = ET.parse(path).getroot()
    writers = root.findall('f:profiles/f:data_writer', NS)
    default = [w for w in writers if w.get('is_default_profile') == 'true']
    assert len(default) == 1
    sup = default[0].find('f:times/f:nackSupressionDuration', NS)
    seconds = int(sup.find('f:sec', NS).text) + int(sup.find('f:nanosec', NS).text) * 1e-9
    assert seconds == pytest.approx(0.020)


def test_every_process_gets_it_unless_the_user_set_their_own(tmp_path, monkeypatch):
    for name in system.dds_environment():
        monkeypatch.delenv(name, raising=False)
    run = System('proposed', 'vfs', 'case1', layout='processes', log_dir=tmp_path / 'a')
    run.domain_id = 42              # what start() leases before it builds the environment
    env = run.env()
    for name, value in system.dds_environment().items():
        assert env[name] == value
    mine = tmp_path / 'mine.xml'
    monkeypatch.setenv('FASTRTPS_DEFAULT_PROFILES_FILE', str(mine))
    monkeypatch.setenv('RMW_FASTRTPS_PUBLICATION_MODE', 'ASYNCHRONOUS')
    run = System('proposed', 'vfs', 'case1', layout='processes', log_dir=tmp_path / 'b')
    run.domain_id = 42
    env = run.env()
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(mine)
    assert env['RMW_FASTRTPS_PUBLICATION_MODE'] == 'ASYNCHRONOUS'
