"""Typed and checked (issue 22): mypy passes from the project's configuration (mypy.ini:
strict on the numerical core, default strictness on the ROS shell), and at least 90 % of the
functions in src/ carry annotations (every parameter but self/cls, and the return)."""

import ast
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MIN_ANNOTATED = 0.90


def _functions():
    for path in sorted((ROOT / 'src').glob('*/*/**/*.py')):
        if '/build/' in str(path) or path.name == 'setup.py':
            continue
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield path, node


def _annotated(fn):
    args = fn.args.posonlyargs + fn.args.args + fn.args.kwonlyargs
    if args and args[0].arg in ('self', 'cls'):
        args = args[1:]
    extra = [a for a in (fn.args.vararg, fn.args.kwarg) if a is not None]
    return fn.returns is not None and all(a.annotation is not None for a in args + extra)


def test_most_functions_are_annotated():
    found = list(_functions())
    bare = [f'{p.relative_to(ROOT)}:{fn.lineno} {fn.name}' for p, fn in found if not _annotated(fn)]
    share = 1 - len(bare) / len(found)
    assert share >= MIN_ANNOTATED, (
        f'{share:.1%} of {len(found)} functions annotated (at least {MIN_ANNOTATED:.0%}); '
        f'first without: {bare[:20]}')


def test_mypy_passes():
    env = dict(os.environ)
    env.pop('MYPYPATH', None)
    out = subprocess.run([sys.executable, '-m', 'mypy', '--config-file', str(ROOT / 'mypy.ini')],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-6000:] + out.stderr[-2000:]
