"""A jitted kernel's start-up (eha_plant.jit, issue 21): loaded from numba's on-disk cache
without numba's context refresh and without coverage.py, and a compile after such a load
still works. In a fresh interpreter, since both happen once per process."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from eha_plant import jit

SCRIPT = r'''
import sys
from eha_bringup import jit_engine
from eha_bringup.commands.options import load_gains
from eha_bringup.scenarios import get_scenario
assert 'coverage' not in sys.modules, 'numba imported coverage.py'
run = lambda: jit_engine.run('proposed', get_scenario('vfs', 'case1'),
                             load_gains(None, 'proposed'), 0.2)
first = run()                     # a compile on a cold cache (saved), else a cached load
hits = sum(jit_engine.last_kernel.function.stats.cache_hits.values())
print('hits', hits)
print('registries', 'numba.np.linalg' in sys.modules)
import numpy as np
from numba import njit            # a new function compiles after the light load

@njit
def f(n):
    return np.zeros(n).sum() + n
assert f(3) == 3.0
print('metrics', first.metrics()['full'])
'''


def _run_script() -> dict[str, str]:
    """SCRIPT's printed values in a fresh interpreter (without coverage measurement)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('COVERAGE_PROCESS_START', 'COVERAGE_PROCESS_CONFIG')}
    out = subprocess.run([sys.executable, '-c', SCRIPT], env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return dict(line.split(' ', 1) for line in out.stdout.splitlines())


@pytest.mark.skipif(not jit.JIT, reason='numba off (EHA_NO_JIT=1)')
def test_a_cached_kernel_loads_without_the_context_refresh_and_compiles_after():
    _run_script()                          # fills the cache if this source state has none yet
    second = _run_script()
    assert second['hits'] == '1', second
    # numba's refresh would have imported its linear-algebra lowering, among every registry
    assert second['registries'] == 'False', second


@pytest.mark.skipif(not jit.JIT or jit.SOURCE_CACHE is None,
                    reason='numba off (EHA_NO_JIT=1) or no source-named cache directory')
def test_the_runtime_library_loads_from_the_cache_and_a_bad_file_is_compiled_again():
    """numba's runtime library (eha_plant.jit._initialize_nrt): written beside the kernels at
    a cached load, read at the next, and a file that does not load is compiled again and
    rewritten; the runs' results do not change."""
    reference = _run_script()              # fills the kernel cache if needed
    first = _run_script()
    files = sorted(Path(jit.SOURCE_CACHE).glob('nrt-*.pickle'))
    assert files, 'no runtime library in the cache directory'
    for f in files:
        f.write_bytes(b'not a pickle')
    again = _run_script()
    assert reference['metrics'] == first['metrics'] == again['metrics']
    assert again['hits'] == '1'
    assert all(f.stat().st_size > 1000 for f in files), 'the bad file was not rewritten'
    assert _run_script()['metrics'] == reference['metrics']
