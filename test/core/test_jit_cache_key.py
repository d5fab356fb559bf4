"""The numba cache's key (eha_plant.jit): every numerical-core source, not the ROS shell or
the command line."""

from pathlib import Path

from eha_plant import jit


def test_the_cache_key_covers_the_numerical_core_only():
    law = b'"""A law (no rclpy in here: the docstring may name it)."""\nimport math\n'
    assert jit._in_hash(Path('eha_controller/ntsmc.py'), law)
    assert jit._in_hash(Path('eha_bringup/jit_engine.py'), b'from eha_plant.jit import njit\n')
    assert not jit._in_hash(Path('eha_bringup/cli.py'), b'import argparse\n')
    assert not jit._in_hash(Path('eha_bringup/commands/sim.py'), b'import json\n')
    assert not jit._in_hash(Path('eha_plant/plant_node.py'),
                            b'import sys\nfrom rclpy.node import Node\n')
    assert not jit._in_hash(Path('eha_bringup/x.py'), b'def f():\n    import rclpy\n')



def test_the_hash_covers_the_kernels_modules_and_what_they_import_only():
    assert jit._imports(b'from a.b import (\n    x,  # note\n    y as z,\n)\n'
                        b'import m, n as k\n    from q import r\n') == \
        {'a.b', 'a.b.x', 'a.b.y', 'm', 'n', 'q', 'q.r'}
    core = jit._core_sources()
    # the kernels' modules, what they import (the engine's parameter resolution), packages
    for m in ('eha_bringup.jit_engine', 'eha_plant.plant', 'eha_controller.ntsmc',
              'eha_observers.monitor', 'eha_bringup.engine', 'eha_bringup.system',
              'eha_controller.trajectory', 'eha_plant'):
        assert m in core, m
    # what no kernel's module imports: editing it does not recompile
    for m in ('eha_bringup.twin', 'eha_bringup.batch', 'eha_bringup.bringup',
              'eha_bringup.commands.sim', 'eha_bringup.cli'):
        assert m not in core, m
