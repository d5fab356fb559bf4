"""The import graph of src/ (issue 22: no circles, rooms of one concept each).

Every module under src/<package>/<package>/ is parsed with ast (nothing is imported). An
edge A -> B is an import of project module B anywhere in A: at module level or inside a
function (a function-level import that dodges a circle at import time is still a circle).
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / 'src'

# Function-level imports are for optional heavy dependencies only: loaded when the one
# command, figure or reader that needs them runs, so that the cores, the nodes and
# `eha --help` start without them.
OPTIONAL_HEAVY = frozenset({
    'matplotlib',                   # figures
    'dask', 'distributed',          # eha_bringup.batch's cluster scheduler
    'multiprocessing', 'tqdm',      # eha_bringup.batch's pool and progress bar (0.02 s of
                                    # the start of a command that maps no batch; issue 21)
    'optuna',                       # eha tune --search optuna
    'numba',                        # the jitted laws and engine (eha_plant.jit: EHA_NO_JIT)
    'rosbags', 'mcap', 'mcap_ros2',  # the bag readers other than the own stream reader
    'zstandard',                    # the stream reader's zstd chunks (NotStreamable without)
})
# Project modules that load an optional heavy dependency at module level, which a
# function-level import of them defers (the only project modules imported so).
HEAVY_MODULES = {'eha_analysis.plots': 'matplotlib'}

# Import circles still there, each a sorted tuple of its modules (none: keep it so).
KNOWN_CYCLES: set = set()

# Function-level imports of project modules (issue 22 counted 91 lines; this test counts
# every imported module: 183 on 3bd6d10, 117 on 8479b61, 51 once the commands imported their
# modules at module level; 3 once only the figures' module (matplotlib) is left: the jitted
# engine is no heavier than the cores, which load numba already). A ceiling that may only go
# down.
MAX_LOCAL_PROJECT_IMPORTS = 3
# Function-level imports of anything else (the standard library, rclpy, numpy...): not
# allowed; the ones still there, a ceiling that may only go down.
MAX_LOCAL_OTHER_IMPORTS = 0

MAX_LINES = 400
# Modules over MAX_LINES, with their length as a ceiling that may only go down (issue 22:
# none is left).
LONG_MODULES: dict[str, int] = {}


def _modules():
    """{dotted name: path} of every project module."""
    out = {}
    for pkg_dir in sorted(SRC.glob('*/*/__init__.py')):
        root = pkg_dir.parent
        if root.name != root.parent.name:
            continue
        for path in sorted(root.rglob('*.py')):
            rel = path.relative_to(root.parent).with_suffix('')
            parts = list(rel.parts)
            if parts[-1] == '__init__':
                parts = parts[:-1]
            out['.'.join(parts)] = path
    return out


MODULES = _modules()
PACKAGES = {name.split('.')[0] for name in MODULES}


def _resolve(name, importer, level):
    """The absolute module name of an import in `importer` (relative imports resolved)."""
    if level == 0:
        return name
    base = importer.split('.')
    is_pkg = MODULES[importer].name == '__init__.py'
    base = base if is_pkg else base[:-1]
    base = base[:len(base) - (level - 1)]
    return '.'.join(base + ([name] if name else []))


def _target(name):
    """The project module an imported name refers to (its longest known prefix), or None."""
    parts = name.split('.')
    while parts:
        cand = '.'.join(parts)
        if cand in MODULES:
            return cand
        parts.pop()
    return None


def _imports(module):
    """[(target module, lineno, function-level?)] of every project import in `module`,
    and [(top-level name, lineno)] of every function-level import of another package."""
    tree = ast.parse(MODULES[module].read_text(), str(MODULES[module]))
    project, external = [], []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            local = in_function or isinstance(
                node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                for alias in child.names:
                    _add(alias.name, child.lineno, local)
            elif isinstance(child, ast.ImportFrom):
                base = _resolve(child.module or '', module, child.level)
                for alias in child.names:
                    full = f'{base}.{alias.name}'
                    _add(full if _target(full) == full else base, child.lineno, local)
            visit(child, local)

    def _add(name, lineno, local):
        target = _target(name)
        if target is not None:
            if target != module:
                project.append((target, lineno, local))
        elif local:
            external.append((name.split('.')[0], lineno))

    visit(tree, False)
    return project, external


GRAPH = {}
LOCAL_PROJECT = []
LOCAL_EXTERNAL = []
for _m in MODULES:
    _p, _e = _imports(_m)
    GRAPH[_m] = sorted({t for t, _, _ in _p})
    LOCAL_PROJECT += [(_m, t, n) for t, n, local in _p if local]
    LOCAL_EXTERNAL += [(_m, t, n) for t, n in _e]


def _cycles():
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def strong(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(tuple(sorted(comp)))

    for v in sorted(GRAPH):
        if v not in index:
            strong(v)
    return out


def _path(component):
    """One circle through a component, as 'a -> b -> a'."""
    members = set(component)
    start = component[0]
    prev, queue = {start: None}, [start]
    while queue:
        v = queue.pop(0)
        for w in GRAPH[v]:
            if w == start:
                chain = [v]
                while prev[chain[-1]] is not None:
                    chain.append(prev[chain[-1]])
                return ' -> '.join(reversed(chain)) + f' -> {start}'
            if w in members and w not in prev:
                prev[w] = v
                queue.append(w)
    return ' <-> '.join(component)


def test_the_walker_sees_the_project():
    assert len(MODULES) > 80
    assert {'eha_common', 'eha_plant', 'eha_bringup'} <= PACKAGES
    assert 'eha_common.blocks' in GRAPH['eha_bringup.engine']


def test_no_import_circle():
    found = _cycles()
    new = [c for c in found if c not in KNOWN_CYCLES]
    assert not new, 'import circles:\n' + '\n'.join(_path(c) for c in new)
    gone = KNOWN_CYCLES - set(found)
    assert not gone, f'circles no longer there, drop them from KNOWN_CYCLES: {gone}'


def test_function_level_project_imports():
    report = '\n'.join(f'{m}:{n} imports {t}' for m, t, n in LOCAL_PROJECT)
    print(f'{len(LOCAL_PROJECT)} function-level imports of project modules:\n{report}')
    assert len(LOCAL_PROJECT) <= MAX_LOCAL_PROJECT_IMPORTS, report
    light = [f'{m}:{n} imports {t}' for m, t, n in LOCAL_PROJECT if t not in HEAVY_MODULES]
    assert not light, 'function-level imports of modules without a heavy dependency ' \
        '(import them at module level):\n' + '\n'.join(light)


@pytest.mark.parametrize('module', sorted(HEAVY_MODULES))
def test_heavy_modules_load_their_dependency_at_module_level(module):
    tree = ast.parse(MODULES[module].read_text())
    top = {a.name.split('.')[0] for node in tree.body if isinstance(node, ast.Import)
           for a in node.names}
    top |= {(node.module or '').split('.')[0] for node in tree.body
            if isinstance(node, ast.ImportFrom)}
    assert HEAVY_MODULES[module] in top and HEAVY_MODULES[module] in OPTIONAL_HEAVY


def test_no_function_level_imports_but_optional_heavy_ones():
    other = sorted((m, t, n) for m, t, n in LOCAL_EXTERNAL if t not in OPTIONAL_HEAVY)
    report = '\n'.join(f'{m}:{n} imports {t}' for m, t, n in other)
    print(f'{len(other)} function-level imports of other packages:\n{report}')
    assert len(other) <= MAX_LOCAL_OTHER_IMPORTS, report


@pytest.mark.parametrize('module', sorted(MODULES))
def test_module_length(module):
    lines = len(MODULES[module].read_text().splitlines())
    ceiling = LONG_MODULES.get(module, MAX_LINES)
    assert lines <= ceiling, f'{MODULES[module]}: {lines} lines (at most {ceiling})'
