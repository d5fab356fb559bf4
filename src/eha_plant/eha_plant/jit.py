"""The one numba switch of the numerical core.

``njit``: compile a kernel (``@njit(cache=True)``), the plant's RK4, the actor-critic network
update, the fault monitor's least squares. ``jitable``: a plain Python function that runs as
Python when called from Python (scalar speed, the same arithmetic) and is compiled into the
jitted closed loop (``eha_bringup.jit_engine``) when a jitted function calls it
(``numba.extending.register_jitable``). With EHA_NO_JIT=1, or without numba, both are the
identity: everything runs as Python.
"""

import os


def _identity(*args, **kwargs):
    if args and callable(args[0]) and len(args) == 1 and not kwargs:
        return args[0]
    return lambda f: f


if os.environ.get('EHA_NO_JIT') == '1':
    njit = jitable = _identity
    JIT = False
else:
    try:
        from numba import njit
        from numba.extending import register_jitable as jitable
        JIT = True
    except ImportError:  # pragma: no cover - numba is pinned in requirements.lock
        njit = jitable = _identity
        JIT = False
