"""Score recorded bags like the paper's Tables 2-3.

Per bag: eRMS, ea = mean|e|, emax in mm over the full run, t >= 1 s, before and after the
fault onset; observer RMS estimation errors; for a run with a fault, the paired metrics
against its fault-free twin given with --twin (eha_analysis.paired; without one a line says
so and the absolute metrics stand alone); RMS valve command; final actor/critic weight
norms; the plant's timing statistics. Several bags: one side-by-side table per case (rows:
trajectory x metric, columns: controllers). Markdown by default, or --json / --csv.
"""

import argparse
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from eha_analysis.bag import BagData, BagError
from eha_analysis.paired import paired_scores
from eha_analysis.runs import Run, Score, StreamedRun
from eha_analysis.scoring import score_bag
from eha_analysis.series import FloatArray, NotStreamable, join
from eha_analysis.streamed import paired_from_bags

from eha_analysis import bag as bagmod
from eha_analysis import scoring
from eha_bringup.commands import UsageError
from eha_common import topics as T


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bags', nargs='+', metavar='BAG', help='bag directory or .mcap file')
    fmt = parser.add_mutually_exclusive_group()
    fmt.add_argument('--json', action='store_true', help='print every score as JSON')
    fmt.add_argument('--csv', action='store_true',
                     help='print CSV (one row per bag x quantity)')
    parser.add_argument('--window', default='full',
                        choices=('full', 'from_1s', 'pre_fault', 'post_fault'),
                        help='error window of the side-by-side table (default: full)')
    parser.add_argument('--plots', metavar='DIR', help='also write the figures (PNG) to DIR')
    parser.add_argument('--twin', metavar='BAG',
                        help='the fault-free twin of the bags with a fault (the same run with '
                             '--fault-severity 0): degradation, peak deviation, recovery')
    parser.add_argument('--reader', default='stream',
                        choices=('stream', 'rosbags', 'mcap', 'memory'),
                        help='stream (default): the own chunk-by-chunk reader, memory '
                             'independent of the run\'s length; rosbags / mcap: streamed '
                             'through that library\'s reader (slower); memory: the whole bag '
                             'loaded (eha_analysis.bag.load_bag)')


def load_scores(paths: Iterable[str | Path], reader: str = 'stream',
                warn: Callable[[str], None] | None = None) -> list[Run]:
    """[(score, run)] for each path (run: runs.StreamedRun, or BagData in memory);
    UsageError (one line naming the file) on a bad bag."""
    runs: list[Run] = []
    for path in paths:
        try:
            score, data = score_bag(path, reader=reader)
        except BagError as exc:
            raise UsageError(str(exc)) from None
        for text in score['warnings']:
            if warn:
                warn(text)
        runs.append((score, data))
    return runs


def _error(data: BagData) -> tuple[FloatArray, FloatArray] | None:
    """(t, e = z_true - z_d) of a bag on its truth's samples, or None."""
    truth, ref = data.series.get(T.TRUTH), data.series.get(T.REFERENCE)
    if truth is None or ref is None or 'z_true' not in truth:
        return None
    ia, (z_d,) = join(truth, ref, 'z_d')
    return truth['t'][ia], truth['z_true'][ia] - z_d


def pair_with_twin(score: Score, data: BagData, twin: BagData) -> None:
    """Put the paired scores of a run with a fault against ``twin`` (BagData) into
    score['faults']['paired'] (eha_analysis.paired, on the samples both have)."""
    fs = score.get('faults')
    run, ref = _error(data), _error(twin)
    if not fs or fs.get('t_fault') is None or run is None or ref is None:
        return
    ia, (e_twin,) = join({'t': run[0]}, {'t': ref[0], 'e': ref[1]}, 'e')
    fs['paired'] = paired_scores(run[0][ia], run[1][ia], e_twin, fs['t_fault'])
    fs['paired_note'] = None


def pair_all(runs: Iterable[Run], twin_path: str | Path, reader: str = 'stream') -> None:
    """pair_with_twin for every run with a fault, streamed (streamed.paired_from_bags:
    memory independent of the runs' length) where both bags stream, else in memory
    (``reader='memory'``, or a bag the stream cannot read with load_bag's semantics);
    UsageError (one line naming the file) on a bad bag."""
    try:
        bagmod.open_bag(twin_path)
    except bagmod.BagError as exc:
        raise UsageError(str(exc)) from None
    twin = None                         # the twin in memory, loaded when first needed
    for score, data in runs:
        fs = score.get('faults')
        if not fs or fs.get('t_fault') is None:
            continue
        try:
            if reader == 'memory' or not isinstance(data, StreamedRun):
                raise NotStreamable('in memory')
            ps = paired_from_bags(data.path, twin_path, fs['t_fault'], reader)
        except NotStreamable:
            if twin is None:
                (_twin_score, twin), = load_scores([twin_path], 'memory')
            if isinstance(data, StreamedRun):
                (_s, data), = load_scores([data.path], 'memory')
            assert isinstance(data, BagData) and isinstance(twin, BagData)  # read in memory
            pair_with_twin(score, data, twin)
            continue
        except bagmod.BagError as exc:
            raise UsageError(str(exc)) from None
        if ps is not None:
            fs['paired'] = ps
            fs['paired_note'] = None


def plots_dir(value: str) -> Path:
    """The --plots directory, created; UsageError (one line) if it cannot be one."""
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise UsageError(f'--plots {path}: exists and is not a directory')
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f'--plots {path}: cannot create the directory '
                         f'({exc.strerror or exc})') from None
    return path


def run(args: argparse.Namespace) -> int:
    plots = plots_dir(args.plots) if args.plots else None

    def warn(text: str) -> None:
        print(f'eha score: warning: {text}', file=sys.stderr)
    runs = load_scores(args.bags, args.reader, warn)
    if args.twin:
        pair_all(runs, args.twin, args.reader)
    scores = [s for s, _ in runs]
    if args.json:
        sys.stdout.write(scoring.to_json(scores) + '\n')
    elif args.csv:
        sys.stdout.write(scoring.to_csv(scores))
    else:
        sys.stdout.write(scoring.markdown(scores, args.window))
    if plots is not None:
        from eha_analysis.plots import write_plots  # local: heavy (matplotlib at import)
        try:
            paths = write_plots(runs, plots)
        except OSError as exc:
            raise UsageError(f'--plots {plots}: {exc.strerror or exc}') from None
        print(f'eha score: wrote {len(paths)} figures to {plots}', file=sys.stderr)
    return 0
