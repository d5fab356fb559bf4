"""The one numba switch of the numerical core.

``njit``: compile a kernel (``@njit(cache=True)``), the plant's RK4, the actor-critic network
update, the fault monitor's least squares. ``jitable``: a plain Python function that runs as
Python when called from Python (scalar speed, the same arithmetic) and is compiled into the
jitted closed loop (``eha_bringup.jit_engine``) when a jitted function calls it
(``numba.extending.register_jitable``). With EHA_NO_JIT=1, or without numba, both are the
identity: everything runs as Python. ``JitStep``: how a block's core declares its step to
the jitted closed loop (its ``@jitable`` function with named arguments, outputs, parameters
and state), from which ``eha_bringup.kernel_source`` generates the kernel.

numba's on-disk cache checks only the source file of the compiled function, not the files of
the functions it calls; the jitted closed loop calls laws from four packages. So the cache
lives in a directory named by a hash of every numerical-core source file of those packages
(``$XDG_CACHE_HOME/eha/numba/<hash>``, the newest ``KEEP_CACHES`` kept; ``NUMBA_CACHE_DIR``
wins if set): changing any law recompiles, never runs stale code. The hashed files are those
that name ``njit`` or ``jitable`` and every module of the four packages they import, directly
or not (compiled code and the globals it freezes can only come from there). The ROS shell (a
module that imports rclpy: no kernel can compile it), the command line (``cli.py``,
``commands/``) and the modules no kernel's module imports (batches, bringup, twin runs,
tolerance, detection) are not part of the hash, so editing them does not cost the next run a
compile (12-25 s of CPU on a loaded 2-core machine).
"""

import hashlib
import os
import pickle
import re
import shutil
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar, cast, overload

from eha_common.registry import installed_entry_points

#: the packages whose functions the kernels compile (their sources name the cache)
CORE_PACKAGES = ('eha_plant', 'eha_controller', 'eha_observers', 'eha_bringup')
#: caches kept (0.4-0.7 MB each): enough for several checkouts of the project on one machine,
#: each with its own sources, without evicting each other's at every run
KEEP_CACHES = 24
_ROS_IMPORT = re.compile(rb'^\s*(?:import|from)\s+rclpy\b', re.MULTILINE)


def _in_hash(path: Path, data: bytes) -> bool:
    """Whether a source file is part of the numerical core (see the module docstring)."""
    return not (path.name == 'cli.py' or path.parent.name == 'commands'
                or (b'rclpy' in data and _ROS_IMPORT.search(data)))


_JIT_USE = re.compile(rb'\b(?:njit|jitable)\b')
_IMPORT = re.compile(rb'^[ \t]*from[ \t]+([\w.]+)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)'
                     rb'|^[ \t]*import[ \t]+([\w., \t]+)', re.MULTILINE)


def _imports(data: bytes) -> set[str]:
    """The module names a source imports (``from M import a, b``: M, M.a and M.b)."""
    out = set()
    for m in _IMPORT.finditer(data):
        if m.group(1):
            module = m.group(1).decode()
            out.add(module)
            for line in m.group(2).decode().strip('()').splitlines():
                for name in line.split('#')[0].split(','):
                    name = name.split(' as ')[0].strip()
                    if name:
                        out.add(f'{module}.{name}')
        else:
            out.update(n.split(' as ')[0].strip() for n in m.group(3).decode().split(','))
    return out


def _core_sources() -> dict[str, bytes]:
    """{module name: source} of the numerical core (see the module docstring)."""
    here = Path(__file__).resolve().parent.parent
    found = {}
    for pkg in CORE_PACKAGES:
        for root in (here / pkg, here.parent / pkg / pkg):     # src layout or installed
            if root.is_dir():
                for f in sorted(root.rglob('*.py')):
                    data = f.read_bytes()
                    if _in_hash(f, data):
                        parts = f.relative_to(root).with_suffix('').parts
                        found['.'.join((pkg, *parts)).removesuffix('.__init__')] = data
                break
    todo = [m for m, data in found.items()        # (the substring test: the regex's speed)
            if (b'njit' in data or b'jitable' in data) and _JIT_USE.search(data)]
    core = set(todo)
    while todo:
        m = todo.pop()
        parents = ['.'.join(m.split('.')[:i]) for i in range(1, m.count('.') + 1)]
        for d in (*_imports(found[m]), *parents):      # a module runs its packages' __init__
            if d in found and d not in core:
                core.add(d)
                todo.append(d)
    return {m: found[m] for m in sorted(core)}


def _source_hash() -> str:
    h = hashlib.blake2b(digest_size=8)
    for module, data in _core_sources().items():
        h.update(module.encode())
        h.update(data)
    return h.hexdigest()


def _cache_dir() -> str | None:
    base = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache') / 'eha' / 'numba'
    path = base / _source_hash()
    try:
        path.mkdir(parents=True, exist_ok=True)
        os.utime(path)
        old = sorted((p for p in base.iterdir() if p.is_dir() and p != path),
                     key=lambda p: p.stat().st_mtime)
        for p in old[:max(0, len(old) - (KEEP_CACHES - 1))]:
            shutil.rmtree(p, ignore_errors=True)
    except OSError:
        return None
    return str(path)


@dataclass(frozen=True)
class JitStep:
    """One block's step as the jitted closed loop calls it, declared by its core (the style
    of python-control's ``NonlinearIOSystem``: named inputs, outputs, state and parameters).

    ``function`` is ``@jitable`` and is called as ``function(*values of args)``; it returns
    a tuple holding the values named by ``outputs``, in order. A name in ``args`` is looked up
    in ``params`` (constants of the run), then ``state`` (the step's own state, initial
    values), then the fields of ``tables`` (output topics computed up front: topic ->
    ``f(n)``, an (n, fields) array, row k the values of step k), then the fields of the
    block's inputs in the block table (``eha_common.blocks``: lag 0 the value of step k,
    lag 1 that of step k-1; field names ``eha_common.topics.FIELDS``). A name in
    ``outputs`` is a state's next value, a field of one of the block's output topics, or
    ``'_'`` (unused). Parameter values are
    floats, bools, arrays or dataclasses of those (the kernel receives those as named
    tuples). The Python cores call the same function (one definition of the step)."""

    function: Callable[..., Any]
    args: tuple[str, ...]
    outputs: tuple[str, ...]
    params: Mapping[str, Any] = field(default_factory=dict)
    state: Mapping[str, Any] = field(default_factory=dict)
    tables: Mapping[str, Callable[[int], Any]] = field(default_factory=dict)

    def with_params(self, **params: Any) -> 'JitStep':
        """The same step with ``params`` added (a parameter shadows a signal of its name)."""
        return JitStep(self.function, self.args, self.outputs, {**self.params, **params},
                       self.state, self.tables)

    def with_table(self, topic: str, table: Callable[[int], Any]) -> 'JitStep':
        """The same step with ``topic``'s values of every step computed up front."""
        return JitStep(self.function, self.args, self.outputs, self.params, self.state,
                       {**self.tables, topic: table})


_F = TypeVar('_F', bound=Callable[..., Any])


@overload
def _identity(fn: _F, /) -> _F: ...


@overload
def _identity(*, cache: bool = ..., **kwargs: Any) -> Callable[[_F], _F]: ...


def _identity(*args: Any, **kwargs: Any) -> Any:
    if args and callable(args[0]) and len(args) == 1 and not kwargs:
        return args[0]
    return lambda f: f


def _import_numba() -> ModuleType:
    """numba, imported without its coverage support when no coverage measurement runs here
    (``numba.misc.coverage_support`` imports coverage.py, 0.05-0.1 s, only to report jitted
    lines to an active measurement; one that runs has imported coverage already)."""
    block = 'coverage' not in sys.modules
    if block:
        cast(Any, sys.modules)['coverage'] = None  # `import coverage` raises ImportError
    try:
        import numba  # local: heavy and optional (numba; this function is its one import)
    finally:
        if block and sys.modules.get('coverage', 0) is None:
            del sys.modules['coverage']
    return numba


def _load_cached_without_refresh() -> None:
    """A kernel loaded from the on-disk cache without numba's context refresh: numba's
    ``Cache.load_overload`` first refreshes the target context, which imports and registers
    every typing and lowering registry (0.2-0.4 s of CPU, the largest part of a cached
    start-up) although loading machine code needs only the runtime (NRT) the code calls. A
    compile (a cache miss) still refreshes the contexts itself (``CompilerBase.__init__``).
    numba is pinned (requirements.lock); another version without these hooks keeps numba's
    own load."""
    from numba.core import caching  # local: optional (numba)
    from numba.core.runtime import nrt  # local: optional (numba)
    cache = caching.Cache
    if not (hasattr(cache, '_guard_against_spurious_io_errors')
            and hasattr(cache, '_load_overload') and hasattr(nrt, 'rtsys')):
        return

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        _initialize_nrt(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    cache.load_overload = load_overload  # type: ignore[method-assign]  # numba's, replaced


def _initialize_nrt(ctx: Any) -> None:
    """numba's runtime initialised (``nrt.rtsys.initialize``) with its library (the atomic
    reference counts, a few functions) loaded as object code from the cache directory
    (2.5 ms) instead of compiled by LLVM at every start (20 ms; issue 21), through numba's
    own serialisation of a cached function's library. The file is named by numba's version
    and the code generator's target (triple, CPU, features), as numba's cache index keys a
    function; a file that does not load is compiled and written again. Without the cache
    directory, with NRT statistics on or with a numba without these hooks, numba's own
    initialisation runs."""
    import numba.core.runtime._nrt_python as helpers  # local: optional (numba)
    from numba.core import config  # local: optional (numba)
    from numba.core.compiler_lock import global_compiler_lock  # local: optional (numba)
    from numba.core.runtime import nrt, nrtdynmod  # local: optional (numba)
    rtsys = nrt.rtsys
    if getattr(rtsys, '_init', False) is True:
        return
    with global_compiler_lock:
        codegen = ctx.codegen()
        if (SOURCE_CACHE is None or getattr(config, 'NRT_STATS', True)
                or getattr(rtsys, '_init', True) is not False
                or not hasattr(nrtdynmod, 'create_nrt_module')
                or not hasattr(helpers, 'c_helpers')):
            rtsys.initialize(ctx)
            return
        for py_name, address in helpers.c_helpers.items():     # as numba's initialize
            nrt.ll.add_symbol(py_name if py_name.startswith('_') else f'NRT_{py_name}', address)
        key = hashlib.blake2b(repr((sys.modules['numba'].__version__,
                                    codegen.magic_tuple())).encode(), digest_size=8)
        path = Path(SOURCE_CACHE) / f'nrt-{key.hexdigest()}.pickle'
        library = None
        try:
            library = codegen.unserialize_library(pickle.loads(path.read_bytes()))
        except Exception:       # absent, or not one numba loads: compiled again below
            library = None
        if library is None:
            ir_module, library = nrtdynmod.create_nrt_module(ctx)
            library.enable_object_caching()
            library.add_ir_module(ir_module)
            library.finalize()
            tmp = path.with_name(f'{path.name}.{os.getpid()}.tmp')
            try:
                tmp.write_bytes(pickle.dumps(library.serialize_using_object_code()))
                os.replace(tmp, path)           # whole or absent for a concurrent reader
            except OSError:
                pass
        rtsys._library = library
        rtsys._init = True


def _extensions_from_shared_scan() -> None:
    """numba's extensions (entry points ``numba_extensions``) looked up in the process's one
    scan of the installed entry points (eha_common.registry.installed_entry_points, which the
    controllers' plug-ins read too) instead of a scan of numba's own at its first call of a
    jitted function (0.01-0.03 s); with an extension installed numba loads them as before."""
    from numba.core import entrypoints  # local: optional (numba)
    if not hasattr(entrypoints, '_already_initialized'):
        return
    numba_init_all = entrypoints.init_all

    def init_all() -> None:
        if not entrypoints._already_initialized:
            if not installed_entry_points(group='numba_extensions', name='init'):
                entrypoints._already_initialized = True    # none to load
        numba_init_all()

    entrypoints.init_all = init_all


#: the cache directory named by the numerical core's sources (the kernels', and data derived
#: from those sources only, e.g. jit_engine.reference); None without JIT, with
#: NUMBA_CACHE_DIR set (not named by the sources) or when it cannot be written
SOURCE_CACHE: str | None = None

if os.environ.get('EHA_NO_JIT') == '1':
    njit = jitable = _identity
    JIT = False
else:
    try:
        numba = _import_numba()
        _load_cached_without_refresh()
        _extensions_from_shared_scan()
        from numba import njit  # type: ignore[assignment]  # numba: the same call forms
        from numba.extending import register_jitable as jitable
        JIT = True
        if not os.environ.get('NUMBA_CACHE_DIR'):
            _dir = _cache_dir()
            if _dir:
                numba.config.CACHE_DIR = SOURCE_CACHE = _dir
    except ImportError:  # pragma: no cover - numba is pinned in requirements.lock
        njit = jitable = _identity
        JIT = False
