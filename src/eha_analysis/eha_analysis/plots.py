"""Headless figures of recorded runs, like the paper's Figures 3-8.

Per (trajectory, case) group of runs: reference and response, tracking error per controller
side by side, observer estimates against the true disturbances, actor and critic weight norms.
The fault onset (first sample with fault_active = 1) is marked in every figure.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402

from eha_analysis.runs import CURVES, Run, Score, StreamedRun  # noqa: E402
from eha_analysis.series import FloatArray, join  # noqa: E402
from eha_common import registry  # noqa: E402
from eha_common import topics as node_io  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from eha_analysis.bag import BagData

#: a curve to draw: (t [s], y)
Curve = tuple[FloatArray, FloatArray]

#: matplotlib's default cycle, one colour per controller in registry order
_CYCLE = ('tab:green', 'tab:blue', 'tab:red', 'tab:orange', 'tab:purple', 'tab:brown',
          'tab:pink', 'tab:olive', 'tab:cyan', 'tab:gray')


def _index(name: str, names: Iterable[str]) -> int:
    names = tuple(names)
    return names.index(name) if name in names else len(names)


def _order(runs: Sequence[Run]) -> list[Run]:
    names = registry.controller_names()
    return sorted(runs, key=lambda r: (_index(r[0]['controller'], names), r[0]['label']))


#: a line keeps at most this many (min, max) pairs: about two per pixel column of the figures
#: (8 in at 110 dpi), so every extreme stays visible and drawing 30000-sample runs is cheap
ENVELOPE = 1000


def envelope(t: npt.ArrayLike, y: npt.ArrayLike, pairs: int = ENVELOPE) -> Curve:
    """(t, y) thinned to the minimum and maximum of each of ``pairs`` equal slices, in time
    order (what an oscilloscope draws); short series unchanged."""
    ta: FloatArray = np.asarray(t)
    ya: FloatArray = np.asarray(y)
    n = len(ya)
    if n <= 4 * pairs:
        return ta, ya
    edges = np.linspace(0, n, pairs + 1).astype(int)
    lo = np.array([a + np.argmin(ya[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)])
    hi = np.array([a + np.argmax(ya[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)])
    idx = np.unique(np.concatenate((lo, hi, [0, n - 1])))
    return ta[idx], ya[idx]


def curves(data: BagData | StreamedRun) -> tuple[dict[str, Curve], dict[str, bool]]:
    """({name: (t, y)} thinned for drawing, {name: not all zero}) of a run: the names of
    :data:`eha_analysis.runs.CURVES` whose topic the run has, 'e' (z - z_d, mm) and
    'e_true' (z_true - z_d, mm). A streamed run (runs.StreamedRun) brings its own
    envelopes; an in-memory one (BagData) is thinned here with :func:`envelope`."""
    if isinstance(data, StreamedRun):
        has = data.topics
        names = [n for n, (tp, _f, _s) in CURVES.items() if tp in has]
        if node_io.REFERENCE in has:
            names += [n for n, tp in (('e', node_io.STATE), ('e_true', node_io.TRUTH))
                      if tp in has]
        return ({n: data.curves[n] for n in names if n in data.curves},
                {n: data.nonzero[n] for n in names if n in data.nonzero})
    series = data.series
    out: dict[str, Curve] = {}
    nonzero: dict[str, bool] = {}
    for name, (tp, fld, scale) in CURVES.items():
        if tp in series:
            y = series[tp][fld] * scale if scale != 1.0 else series[tp][fld]
            out[name] = envelope(series[tp]['t'], y)
            nonzero[name] = bool(np.any(y != 0))
    ref = series.get(node_io.REFERENCE)
    for name, tp, fld in (('e', node_io.STATE, 'z'), ('e_true', node_io.TRUTH, 'z_true')):
        pos = series.get(tp)
        if pos is not None and ref is not None:
            ia, (z_d,) = join(pos, ref, 'z_d')
            out[name] = envelope(pos['t'][ia], (pos[fld][ia] - z_d) * 1e3)
            nonzero[name] = True
    return out, nonzero


def _line(ax: Axes, curve: Curve, **kwargs: Any) -> list[Line2D]:
    return ax.plot(*curve, **kwargs)


def _mark_fault(ax: Axes, t_fault: float | None) -> None:
    if t_fault is not None:
        ax.axvline(t_fault, color='k', ls='--', lw=0.9, label='fault onset')


def _label(score: Score) -> str:
    return str(registry.label(score['controller']))


def _color(score: Score) -> str | None:
    names = registry.controller_names()
    i = _index(score['controller'], names)
    return _CYCLE[i % len(_CYCLE)] if i < len(names) else None


def _fault(runs: Sequence[Run]) -> float | None:
    return next((s['t_fault'] for s, _ in runs if s['t_fault'] is not None), None)


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig_response(runs: Sequence[Run], title: str, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4.2))
    ref_done = False
    for score, data in runs:
        c, _nz = curves(data)
        if 'z_d' in c and not ref_done:
            _line(ax, c['z_d'], color='k', lw=2.2, alpha=0.35, label='reference $z_d$')
            ref_done = True
        if 'z' in c:
            _line(ax, c['z'], color=_color(score), lw=1.0, label=_label(score))
    _mark_fault(ax, _fault(runs))
    ax.set(xlabel='time t [s]', ylabel='position z [mm]', title=f'{title}: reference and response')
    ax.grid(alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    return _save(fig, path)


def fig_error(runs: Sequence[Run], title: str, path: Path) -> Path:
    n = len(runs)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6), sharey=True, squeeze=False)
    t_fault = _fault(runs)
    for ax, (score, data) in zip(axes[0], runs, strict=False):
        c, _nz = curves(data)
        if 'e' in c:
            _line(ax, c['e'], color=_color(score), lw=0.9, label=f'$e_1$ {_label(score)}')
        _mark_fault(ax, t_fault)
        ax.set(xlabel='time t [s]', title=_label(score))
        ax.grid(alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    axes[0][0].set_ylabel('tracking error $e_1 = z - z_d$ [mm]')
    fig.suptitle(f'{title}: tracking error')
    return _save(fig, path)


def fig_observers(runs: Sequence[Run], title: str, path: Path) -> Path:
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    t_fault = _fault(runs)
    truth_done = False
    for score, data in runs:
        c, nz = curves(data)
        if 'sigma1' in c and not truth_done:
            _line(a1, c['sigma1'], color='k', lw=2.0, alpha=0.35, label=r'true $\sigma_1$')
            _line(a2, c['sigma2'], color='k', lw=2.0, alpha=0.35, label=r'true $\sigma_2$')
            truth_done = True
        if nz.get('sigma1_hat'):
            _line(a1, c['sigma1_hat'], color=_color(score), lw=0.9,
                  label=rf'$\hat\sigma_1$ {_label(score)}')
        if nz.get('sigma2_hat'):
            _line(a2, c['sigma2_hat'], color=_color(score), lw=0.9,
                  label=rf'$\hat\sigma_2$ {_label(score)}')
    for ax in (a1, a2):
        _mark_fault(ax, t_fault)
        ax.grid(alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    a1.set(ylabel=r'mismatched disturbance $\sigma_1$ [N]',
           title=f'{title}: disturbance observers')
    a2.set(xlabel='time t [s]', ylabel=r'matched disturbance $\sigma_2$ [N/s]')
    return _save(fig, path)


def fig_weights(runs: Sequence[Run], title: str, path: Path) -> Path:
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    t_fault = _fault(runs)
    for score, data in runs:
        c, _nz = curves(data)
        if 'wa_norm' not in c:
            continue
        _line(a1, c['wa_norm'], color=_color(score), lw=1.0, label=_label(score))
        _line(a2, c['wc_norm'], color=_color(score), lw=1.0, label=_label(score))
    for ax in (a1, a2):
        _mark_fault(ax, t_fault)
        ax.grid(alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    a1.set(ylabel=r'actor weight norm $\|w_a\|$ [-]', title=f'{title}: actor-critic weights')
    a2.set(xlabel='time t [s]', ylabel=r'critic weight norm $\|w_c\|$ [-]')
    return _save(fig, path)


FIGURES: tuple[tuple[str, Callable[[Sequence[Run], str, Path], Path]], ...] = (
    ('response', fig_response), ('error', fig_error), ('observers', fig_observers),
    ('weights', fig_weights))


def write_plots(runs: Sequence[Run], out_dir: str | Path) -> list[Path]:
    """runs: [(score dict, BagData or runs.StreamedRun)]; writes PNGs per (trajectory,
    case); returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    groups: dict[tuple[str, str], list[Run]] = {}
    for score, data in runs:
        groups.setdefault((score['trajectory'], score['case']), []).append((score, data))

    def gkey(k: tuple[str, str]) -> tuple[int, int, str, str]:
        t, c = k
        return (_index(t, registry.TRAJECTORIES), _index(c, registry.CASE_NAMES), t, c)
    paths = []
    for traj, case in sorted(groups, key=gkey):
        group = _order(groups[(traj, case)])
        title = f'{traj} / {case}'
        for name, func in FIGURES:
            if name == 'weights' and not any('wa_norm' in curves(d)[0] for _, d in group):
                continue
            paths.append(func(group, title, out / f'{traj}_{case}_{name}.png'))
    return paths
