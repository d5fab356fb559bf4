"""The comparison of ``eha report`` (docs/comparison.md): its cases, and what its runs say,
as tables (markdown) and figures; the runs themselves and the document are
eha_bringup.commands.report's.

``results``: {section key: metrics} as the report's runs return them, keyed
``('main', profile, controller, trajectory, case)`` and
``('ablation', profile, label, trajectory, case, seed)``; metrics in mm (eRMS, ea, emax,
eRMS after the onset) and V (max |u|), or ``{'diverged': ...}``.
"""

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from eha_common import registry

#: the paper's two cases: the main tables
MAIN_CASES = ('case1', 'case2')

#: the paper's ordering of Tables 2-3 (best first)
PAPER_ORDER = ('proposed', 'bsmcdo', 'dbc')

#: the ablation's variants of the proposed controller: (label, gain changes)
ABLATION: tuple[tuple[str, dict[str, Any]], ...] = (('AC on', {}),
                                                   ('AC off', {'use_actor_critic': False}))

#: one run's metrics (mm, V), or {'diverged': ...}
Metrics = Mapping[str, Any]
#: {section key: metrics} (see the module docstring)
Results = Mapping[tuple[Any, ...], Metrics]



def fault_cases() -> tuple[str, ...]:
    """The cases with a fault, but case2 (in the main tables): paired with case1."""
    return tuple(k for k in registry.CASE_NAMES
                 if registry.CASES[k].fault is not None and k not in MAIN_CASES)



def onset_of(case: str) -> float:
    """The fault onset [s] of ``case``'s fault, or that of case2 for case1 (its twin)."""
    c = registry.CASES[case]
    t0 = c.t0 if c.t0 is not None else registry.CASES['case2'].t0
    assert t0 is not None           # case2 has a fault
    return float(t0)



def ablation_profile(profiles: Sequence[str]) -> str:
    """The most physical profile of ``profiles``: bench, else realistic, else the last."""
    for p in ('bench', 'realistic'):
        if p in profiles:
            return p
    return profiles[-1]



def _fmt(m: Metrics | None, keys: Sequence[str] = ('erms', 'ea', 'emax')) -> str:
    if m is None:
        return '-'
    if 'diverged' in m:
        return 'diverged'
    return ' / '.join(f'{m[k]:.4f}' for k in keys)



def over_still(e: float, ref: float) -> float:
    """e / ref, NaN where the reference is 0 (a trajectory that has not moved yet)."""
    return e / ref if ref > 0.0 else math.nan



def ordering(row: Mapping[str, Metrics]) -> list[str]:
    """Controllers by eRMS, best first ({controller: metrics}); diverged runs last."""
    return sorted(row, key=lambda c: row[c].get('erms', math.inf))



def paper_order_holds(row: Mapping[str, Metrics]) -> bool:
    order = [c for c in ordering(row) if c in PAPER_ORDER]
    return tuple(order) == PAPER_ORDER



def main_table(results: Results, profile: str, still: Mapping[str, Metrics]) -> str:
    """Markdown: one row per trajectory x case, eRMS / ea / emax per controller (mm), the
    motionless piston's, the worst ratio to it and the largest |u|."""
    ctls = [c.name for c in registry.BUILTIN_CONTROLLERS]
    lines = ['| trajectory | case | ' + ' | '.join(registry.label(c) for c in ctls)
             + ' | motionless piston | worst eRMS / motionless | max abs(u) [V] | order '
             '(best first) |', '|---|---|' + '---|' * (len(ctls) + 4)]
    for case in MAIN_CASES:
        for traj in registry.TRAJECTORIES:
            got = {c: results.get(('main', profile, c, traj, case)) for c in ctls}
            if any(v is None for v in got.values()):
                continue
            row = {c: v for c, v in got.items() if v is not None}
            ratios = [over_still(v['erms'], still[traj]['erms']) if 'erms' in v else math.inf
                      for v in row.values()]
            worst = max((r for r in ratios if not math.isnan(r)), default=math.nan)
            umax = max(v.get('u_max', math.inf) for v in row.values())
            order = ' < '.join(registry.label(c) for c in ordering(row))
            label = f'{traj} (held out)' if registry.held_out(traj) else traj
            lines.append(f'| {label} | {case} | ' + ' | '.join(_fmt(v) for v in row.values())
                         + f' | {_fmt(still[traj])} | {worst:.2g} | {umax:.3g} | '
                         f'{order} |')
    return '\n'.join(lines) + '\n'



def fault_table(results: Results, profile: str
                ) -> tuple[str, dict[tuple[str, str], tuple[str, float, str, float]]]:
    """Markdown: per fault case and trajectory, each controller's post-fault eRMS (mm) and
    its ratio to the fault-free twin's on the same window; who degrades least."""
    ctls = [c.name for c in registry.BUILTIN_CONTROLLERS]
    lines = ['| case | trajectory | ' + ' | '.join(registry.label(c) for c in ctls)
             + ' | least degraded | lowest post-fault eRMS |', '|---|---|'
             + '---|' * (len(ctls) + 2)]
    best: dict[tuple[str, str], tuple[str, float, str, float]] = {}
    for case in fault_cases():
        for traj in registry.PAPER_TRAJECTORIES:
            cells: list[str] = []
            ratio: dict[str, float] = {}
            after: dict[str, float] = {}
            for c in ctls:
                m = results.get(('main', profile, c, traj, case))
                twin = results.get(('main', profile, c, traj, 'case1'))
                if m is None or twin is None:
                    cells.append('-')
                    continue
                if 'diverged' in m or 'diverged' in twin:
                    cells.append('diverged')
                    ratio[c] = after[c] = math.inf
                    continue
                ratio[c] = m['erms_after'] / twin['erms_after']
                after[c] = m['erms_after']
                cells.append(f'{m["erms_after"]:.4f} (x{ratio[c]:.3g})')
            if not ratio:
                continue
            least = min(ratio, key=ratio.__getitem__)
            lowest = min(after, key=after.__getitem__)
            best[(case, traj)] = (least, ratio[least], lowest, after[lowest])
            lines.append(f'| {case} | {traj} | ' + ' | '.join(cells)
                         + f' | {registry.label(least)} (x{ratio[least]:.3g}) | '
                         f'{registry.label(lowest)} ({after[lowest]:.4f}) |')
    return '\n'.join(lines) + '\n', best



def ablation_summary(results: Results, profile: str,
                     seeds: Sequence[int]) -> tuple[str, str]:
    """(markdown, verdict): AC on and off per run, mean over the seeds and the spread (max -
    min), the change; the verdict says whether the actor-critic helps beyond the spread."""
    lines = ['| run | AC on eRMS (mean, spread) | AC off eRMS (mean, spread) | change with AC '
             '| beyond the spread |', '|---|---|---|---|---|']
    helps = hurts = same = 0
    for case in MAIN_CASES:
        for traj in registry.TRAJECTORIES:
            vals: dict[str, tuple[float, float]] = {}
            for label, _ in ABLATION:
                e = [results.get(('ablation', profile, label, traj, case, s), {})
                     .get('erms', math.inf) for s in seeds]
                vals[label] = (float(np.mean(e)), float(np.max(e) - np.min(e)))
            (on, s_on), (off, s_off) = vals['AC on'], vals['AC off']
            if not (math.isfinite(on) and math.isfinite(off)):
                lines.append(f'| {traj} {case} | {on:.5f} | {off:.5f} | - | - |')
                continue
            change = 100.0 * (on - off) / off
            beyond = abs(on - off) > max(s_on, s_off)
            if beyond and on < off:
                helps += 1
            elif beyond:
                hurts += 1
            else:
                same += 1
            lines.append(f'| {traj} {case} | {on:.5f} ({s_on:.5f}) | {off:.5f} ({s_off:.5f}) | '
                         f'{change:+.1f} % | {"yes" if beyond else "no"} |')
    n = helps + hurts + same
    if helps > n / 2:
        verdict = f'the actor-critic helps: it lowers eRMS beyond the seeds\' spread in ' \
                  f'{helps} of {n} runs'
    elif hurts > n / 2:
        verdict = f'the actor-critic hurts: it raises eRMS beyond the seeds\' spread in ' \
                  f'{hurts} of {n} runs'
    else:
        verdict = f'the actor-critic does not help measurably: lower beyond the seeds\' ' \
                  f'spread in {helps} of {n} runs, higher in {hurts}, within it in {same}'
    return '\n'.join(lines) + '\n', verdict



def _grouped_bars(path: str | Path, figsize: tuple[float, float],
                  series: Sequence[tuple[str, Sequence[float]]], ticks: Sequence[str],
                  tick_size: float, hline: tuple[float, str], ylabel: str, title: str) -> None:
    """One log-scale bar chart: ``series`` [(label, [y per group])] side by side per group,
    the dashed line ``hline`` (value, label), the groups' ``ticks``."""
    import matplotlib  # local: heavy (matplotlib, 0.4-1.2 s), figures only
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # local: as above (matplotlib)
    fig, ax = plt.subplots(figsize=figsize)
    width = 0.8 / len(series)
    for i, (label, y) in enumerate(series):
        ax.bar(np.arange(len(ticks)) + (i - (len(series) - 1) / 2) * width, y, width,
               label=label)
    ax.axhline(hline[0], color='k', lw=0.8, ls='--', label=hline[1])
    ax.set_yscale('log')
    ax.set_xticks(range(len(ticks)), ticks, fontsize=tick_size)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)



def figure_main(results: Results, profile: str, still: Mapping[str, Metrics],
                path: str | Path) -> None:
    groups = [(t, k) for k in MAIN_CASES for t in registry.TRAJECTORIES]
    series = [(registry.label(c.name),
               [over_still(results.get(('main', profile, c.name, t, k), {}).get('erms', np.nan),
                      still[t]['erms']) for t, k in groups])
              for c in registry.BUILTIN_CONTROLLERS]
    _grouped_bars(path, (9, 3.8), series,
                  [f'{t}{"*" if registry.held_out(t) else ""}\n{k}' for t, k in groups], 8,
                  (0.1, '1/10 of a motionless piston'), 'eRMS / motionless piston',
                  f'{profile}: eRMS over a motionless piston\'s (* held out of tuning)')



def figure_faults(results: Results, profile: str, path: str | Path) -> None:
    groups = [(k, t) for k in fault_cases() for t in registry.PAPER_TRAJECTORIES]

    def degradation(c: str, k: str, t: str) -> float:
        m = results.get(('main', profile, c, t, k), {})
        twin = results.get(('main', profile, c, t, 'case1'), {})
        return (m['erms_after'] / twin['erms_after']
                if 'erms_after' in m and 'erms_after' in twin else np.nan)
    series = [(registry.label(c.name), [degradation(c.name, k, t) for k, t in groups])
              for c in registry.BUILTIN_CONTROLLERS]
    _grouped_bars(path, (10, 3.8), series,
                  ['\n'.join(k.split('_')) + f'\n{t}' for k, t in groups], 7,
                  (2.0, '2x'), 'post-fault eRMS / fault-free twin',
                  f'{profile}: degradation under each fault case')
