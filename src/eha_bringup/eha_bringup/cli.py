"""The ``eha`` command-line tool: ``eha {sim,run,compare,score,replay} ...``.

Thin dispatcher: each subcommand lives in its own module under
:mod:`eha_bringup.commands`, imported only when it is used.
"""

import argparse
import atexit
import gc
import importlib
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from eha_common.blocks import BadReference, check_references

from eha_bringup import batch
from eha_bringup.commands import COMMANDS, UsageError


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f'{self.prog}: error: {message}\n')


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or only of ``only`` (a known subcommand's name: the
    others' modules are not imported, which a single ``eha sim`` would pay 0.1-0.3 s for)."""
    parser = _Parser(prog='eha',
                     description='EHA fault-tolerant control reference (Phan & Ahn 2022).')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', parser_class=_Parser)
    sub.required = True
    for name, (module, helptext) in COMMANDS.items():
        if only in COMMANDS and name != only:
            continue
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
            continue  # subcommand not part of this build
        p = sub.add_parser(name, help=helptext, description=(mod.__doc__ or helptext).strip())
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _build_parser_without_gc(only: str | None) -> argparse.ArgumentParser:
    """:func:`build_parser` with the cyclic garbage collector paused while it imports the
    command's modules (numpy, numba, the cores: 0.3 s), then the objects they made frozen
    (``gc.freeze``: never traversed again) and the collector back on. Issue 21: its
    collections while hundreds of thousands of module objects are created took 0.05-0.1 s of
    each ``eha sim`` and found no garbage; afterwards it collects what the command makes."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        return build_parser(only=only)
    finally:
        gc.freeze()
        if enabled:
            gc.enable()


def main(argv: Sequence[str] | None = None) -> int:
    """The tool on ``argv`` (default: the process's command line, which also pauses the
    garbage collector while the command's modules load, :func:`_build_parser_without_gc`)."""
    own = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    only = argv[0] if argv else None
    parser = _build_parser_without_gc(only) if own else build_parser(only=only)
    args = parser.parse_args(argv)
    try:
        check_references()      # a wrong 'module:attr' of the block table fails here
        if not hasattr(args, 'scheduler'):
            return int(args._run(args) or 0)
        # a command that runs batches: every batch.map_runs of it on the chosen scheduler
        try:
            scope = batch.session_of(args)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        with scope:
            return int(args._run(args) or 0)
    except (UsageError, BadReference) as exc:
        print(f'eha {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def exit_without_teardown(code: int) -> NoReturn:
    """Exit with ``code`` as ``sys.exit`` would, but without the interpreter's teardown, which
    frees every module's objects one by one: 0.06-0.08 s once numba is loaded (issue 21).
    The exit handlers run first (logging, multiprocessing, coverage, weakref finalizers) and
    the standard streams are flushed; what is skipped is only the freeing. For a command
    that declares ``TEARDOWN = False`` (it writes its files closed, ``eha sim``)."""
    try:
        atexit._run_exitfuncs()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):      # closed or broken (a pipe): as at teardown
                pass
        os._exit(code)


def _teardown(argv: Sequence[str]) -> bool:
    """Whether the command of ``argv`` wants the interpreter's teardown (the default), or a
    profiler or tracer runs (``python -m cProfile -m eha_bringup.cli``: it writes after)."""
    if sys.getprofile() is not None or sys.gettrace() is not None:
        return True
    entry = COMMANDS.get(argv[0]) if argv else None
    module = sys.modules.get(entry[0]) if entry else None
    return bool(getattr(module, 'TEARDOWN', True))


if __name__ == '__main__':
    _code = main()
    if not _teardown(sys.argv[1:]):
        exit_without_teardown(_code)
    sys.exit(_code)
