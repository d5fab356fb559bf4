"""The comparison report: tables (markdown + CSV), figures and a summary of who wins where.

Layout of a report directory:

- ``report.md``: summary, the Tables 2-3 layout (full run and t >= 1 s), per-run details,
  links to the figures, failed runs if any;
- ``table.csv``: the side-by-side tables (case, trajectory, metric, one column per controller);
- ``scores.csv`` / ``scores.json``: every quantity of every run;
- ``figures/*.png``: per (trajectory, case) response, error, observers, weights;
- with faults (:func:`write_fault_report`, ``eha compare --faults``): ``faults.md``,
  ``faults.csv`` and ``figures/faults/<label>.png``.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from pathlib import Path

from eha_analysis import faults, paper_tables, scoring
from eha_analysis.runs import Run, Score


def summary_lines(scores: Sequence[Score], window: str = 'from_1s') -> list[str]:
    """Plain sentences: best controller per case x trajectory by eRMS, and overall wins."""
    lines = []
    wins: dict[str, int] = {}
    for case, traj, best, val, runner, rval in scoring.winners(scores, window):
        wins[best] = wins.get(best, 0) + 1
        if runner != '-' and math.isfinite(rval) and rval > 0:
            gain = 100.0 * (rval - val) / rval
            lines.append(f'- {case} / {traj}: **{best}** wins (eRMS {val:.4g} mm), '
                         f'{gain:.1f}% below the runner-up {runner} ({rval:.4g} mm).')
        else:
            lines.append(f'- {case} / {traj}: **{best}** (eRMS {val:.4g} mm), no competitor.')
    if wins:
        total = sum(wins.values())
        order = sorted(wins.items(), key=lambda kv: -kv[1])
        lines.append('')
        lines.append('Wins by eRMS (t >= 1 s): ' + ', '.join(f'{c} {n}/{total}'
                                                            for c, n in order) + '.')
    post = [s for s in scores if s['tracking'] and 'post_fault' in s['tracking']
            and math.isfinite(s['tracking']['post_fault']['erms'])]
    if post:
        lines.append('')
        lines.append('After the fault onset (eRMS post-fault, mm): ' + '; '.join(
            f'{s["controller"]} {s["trajectory"]}/{s["case"]} '
            f'{s["tracking"]["post_fault"]["erms"]:.4g}' for s in post) + '.')
    return lines


def write_report(runs: Sequence[Run], out_dir: str | Path, *,
                 failures: Iterable[tuple[str, str]] = (),
                 title: str = 'EHA controller comparison', notes: Iterable[str] = ()) -> Path:
    """runs: [(score, BagData)]; failures: [(run name, message)]. Returns report.md's path."""
    from eha_analysis.plots import write_plots  # local: heavy (matplotlib at import)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scores = [s for s, _ in runs]
    figures = write_plots(runs, out / 'figures') if runs else []
    (out / 'table.csv').write_text(scoring.table_csv(scores, 'full') if scores else '')
    (out / 'scores.csv').write_text(scoring.to_csv(scores))
    (out / 'scores.json').write_text(scoring.to_json(scores) + '\n')
    md = [f'# {title}', '']
    md += list(notes) + ([''] if notes else [])
    md += ['## Summary', '']
    md += summary_lines(scores) if scores else ['No run produced a usable bag.']
    md.append('')
    if failures:
        md += ['## Failed runs', '']
        md += [f'- {name}: {message.splitlines()[0] if message else "failed"}'
               for name, message in failures]
        md.append('')
    warnings = [w for s in scores for w in s['warnings']]
    if warnings:
        md += ['## Warnings', ''] + [f'- {w}' for w in warnings] + ['']
    if scores:
        md += ['## Tracking error (layout of the paper\'s Tables 2-3)', '']
        md.append(scoring.markdown(scores, 'full').split('### per run')[0].rstrip())
        md.append('')
        md.append(scoring.markdown(scores, 'from_1s').split('### per run')[0].rstrip())
        ours = {(sc['controller'], sc['trajectory'], sc['case']): sc['tracking']['full']
                for sc in scores if sc['tracking'] and 'full' in sc['tracking']}
        if any((c, t, k) in ours for (k, t) in paper_tables.TABLES
               for c in paper_tables.CONTROLLERS):
            md += ['', "## Next to the paper's Tables 2-3 (eRMS, mm, full run)", '',
                   paper_tables.side_by_side({'this report': ours}, 'erms').rstrip()]
        md += ['', '## Per run', '']
        md.append(scoring.markdown(scores, 'full').split('### per run\n')[1].rstrip())
        md += ['', '## Figures', '']
        md += [f'![{p.stem}](figures/{p.name})' for p in figures]
    path = out / 'report.md'
    path.write_text('\n'.join(md) + '\n')
    return path


def write_fault_report(runs: Sequence[Run], out_dir: str | Path) -> list[Path]:
    """faults.md, faults.csv and figures/faults/<label>.png (error with the onset and the
    alarm marked) for [(score, BagData or runs.StreamedRun)]; returns the paths written."""
    out = Path(out_dir)
    (out / 'figures' / 'faults').mkdir(parents=True, exist_ok=True)
    scores = [s for s, _ in runs]
    paths = [out / 'faults.md']
    (out / 'faults.md').write_text('# Faults: detection, estimation, recovery\n\n'
                                   'Definitions: docs/faults.md.\n\n' + faults.markdown(scores))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    w.writerow(['bag', 'controller', 'trajectory', 'quantity', 'value'])
    for s in scores:
        for q, v in faults.rows(s.get('faults')):
            w.writerow([s['label'], s['controller'], s['trajectory'], q,
                        '' if v is None else v])
    (out / 'faults.csv').write_text(buf.getvalue())
    paths.append(out / 'faults.csv')
    import matplotlib  # local: heavy (matplotlib, 0.4-1.2 s), figures only
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # local: as above (matplotlib)

    from eha_analysis.plots import curves  # local: heavy (matplotlib at import)
    for s, data in runs:
        c, _nz = curves(data)
        if 'e_true' not in c:
            continue
        fig, ax = plt.subplots(figsize=(8, 3.2))
        ax.plot(*c['e_true'], lw=0.8, label='e (true position)')
        fs = s.get('faults') or {}
        if fs.get('t_fault') is not None:
            ax.axvline(fs['t_fault'], color='k', ls='--', lw=0.9, label='fault onset')
        if fs.get('t_alarm') is not None:
            ax.axvline(fs['t_alarm'], color='tab:red', ls=':', lw=1.2,
                       label=f'alarm ({fs.get("isolated") or "?"})')
        ax.set_xlabel('t [s]')
        ax.set_ylabel('e [mm]')
        ax.set_title(f'{s["label"]}: {",".join(fs.get("fault_types") or []) or "no fault"}')
        ax.legend(loc='upper right', fontsize=8)
        fig.tight_layout()
        p = out / 'figures' / 'faults' / f'{s["label"]}.png'
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)
    figs = [p for p in paths if p.suffix == '.png']
    if figs:
        with open(out / 'faults.md', 'a') as f:
            f.write('\n## Figures\n\n' + ''.join(
                f'![{p.stem}](figures/faults/{p.name})\n' for p in figs))
    return paths
