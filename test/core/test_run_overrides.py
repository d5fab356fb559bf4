"""``eha run --set``: a value wins over every file a node gets, the scenario's own node
sections included (``fault.t0`` of case2 lives in the scenario file's plant section).

rclpy applies a node's ``/**`` overrides before its own section's, whatever file each comes
from, so a ``--set`` value only in ``/**`` of the last file loses to a node section of an
earlier one: it has to be in the section of every block that declares it (it was not, and
``eha run --set fault.t0=2`` ran case2 with its leak at 10 s)."""

from eha_bringup.cli import build_parser
from eha_bringup.commands.run import parse_overrides, with_profile

from eha_common import blocks


def _overrides(argv):
    args = build_parser(only='run').parse_args(['run', *argv])
    return with_profile(parse_overrides(args.set), args, args.controller)


def test_set_goes_into_the_section_of_every_block_that_declares_it():
    out = _overrides(['--case', 'case2', '--set', 'fault.t0=2.0', '--set', 'gains.k1=40',
                      '--set', 'plant.m=6.0'])
    assert out['plant']['fault.t0'] == 2.0
    assert out['position_loop']['gains.k1'] == 40.0
    for b in blocks.BLOCKS:
        section = out.get(b.name, {})
        assert section.get('plant.m') == 6.0, b.name       # every block declares plant.*
        if b.name != 'plant':
            assert 'fault.t0' not in section, b.name
        if b.name != 'position_loop':
            assert 'gains.k1' not in section, b.name


def test_without_set_the_sections_are_the_profiles_and_the_gain_files():
    out = _overrides(['--case', 'case2'])
    assert 'fault.t0' not in out.get('plant', {})
    assert out['position_loop']['gains.k1'] > 0     # the tuned gain set's
