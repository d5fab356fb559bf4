"""The paper's Tables 2-3 (mm, as printed) next to ours, with its relative improvements.

Table 2 is case study 1, Table 3 case study 2; rows "Ramp" and "VPS" (the vfs demand). The
text quotes 0.0351 mm for the sine on case 1, i.e. Table 2 may swap its two row labels, and
several rows have ea > eRMS, impossible for ea = mean |e| (paper-notes); the values are kept
as printed. The improvement of the proposed controller over a baseline B is computed as the
paper does: (eRMS_proposed - eRMS_B) / eRMS_B (the text quotes -73.9 % and -48.4 % for vfs
case 2; Table 3 gives -72.3 % and -48.4 %), and the same for ea (text: -79.8 %, -60.8 %;
Table 3: -79.8 %, -60.9 %). The text claims nothing for emax.
"""

from __future__ import annotations

METRICS = ('erms', 'ea', 'emax')
CONTROLLERS = ('dbc', 'bsmcdo', 'proposed')

#: {(case, trajectory): {controller: (eRMS, ea, emax)}} [mm]
TABLES: dict[tuple[str, str], dict[str, tuple[float, float, float]]] = {
    ('case1', 'ramp'): {'dbc': (0.1027, 0.1103, 0.2644), 'bsmcdo': (0.0637, 0.0726, 0.2381),
                        'proposed': (0.0351, 0.0298, 0.1954)},
    ('case1', 'vfs'): {'dbc': (0.0986, 0.1009, 0.1542), 'bsmcdo': (0.0727, 0.0869, 0.1194),
                       'proposed': (0.0278, 0.0201, 0.0980)},
    ('case2', 'ramp'): {'dbc': (0.1190, 0.1201, 0.4198), 'bsmcdo': (0.1024, 0.1106, 0.2684),
                        'proposed': (0.0838, 0.0778, 0.2106)},
    ('case2', 'vfs'): {'dbc': (0.1595, 0.1768, 0.1986), 'bsmcdo': (0.0857, 0.0912, 0.1458),
                       'proposed': (0.0442, 0.0357, 0.1260)},
}
#: the improvements the paper's text claims [%], by metric: each stands only beside the
#: metric it claims (vfs case 2: eRMS -73.9 / -48.4, ea -79.8 / -60.8; nothing for emax)
TEXT_CLAIMS: dict[str, dict[tuple[str, str], dict[str, float]]] = {
    'erms': {('case2', 'vfs'): {'dbc': -73.9, 'bsmcdo': -48.4}},
    'ea': {('case2', 'vfs'): {'dbc': -79.8, 'bsmcdo': -60.8}},
}


def text_claims(case: str, trajectory: str, metric: str = 'erms') -> dict[str, float] | None:
    """{baseline: claimed improvement [%]} of the text for this row and metric, or None."""
    return TEXT_CLAIMS.get(metric, {}).get((case, trajectory))


def improvement(proposed: float | None, baseline: float | None) -> float | None:
    """Relative change of the proposed controller's value over a baseline's [%]."""
    if baseline is None or proposed is None or baseline == 0:
        return None
    return 100.0 * (proposed - baseline) / baseline


def paper_values(case: str, trajectory: str,
                 metric: str = 'erms') -> dict[str, float] | None:
    row = TABLES.get((case, trajectory))
    if row is None:
        return None
    i = METRICS.index(metric)
    return {c: v[i] for c, v in row.items()}


def _cell(x: float | None, fmt: str = '{:.4f}') -> str:
    return '-' if x is None else fmt.format(x)


def _pct(x: float | None) -> str:
    return '-' if x is None else f'{x:+.1f} %'


def side_by_side(sets: dict[str, dict[tuple[str, str, str], dict[str, float]]],
                 metric: str = 'erms',
                 still: dict[str, dict[str, float]] | None = None) -> str:
    """Markdown: for every (case, trajectory) of the paper's tables, the paper's values and
    ours for each named set, with the proposed controller's improvement over DBC and BSMCDO
    (the text's claim beside the paper's row, for the metric it claims only).
    ``sets``: {set name: {(controller, trajectory, case): {metric: value}}} (mm);
    ``still``: {trajectory: {metric: value}} of a motionless piston, a last column."""
    head = '| case | trajectory | set | DBC | BSMCDO | Proposed | proposed vs DBC | ' \
        'proposed vs BSMCDO |'
    lines = [head + (' motionless piston |' if still is not None else ''),
             '|---|---|---|---|---|---|---|---|' + ('---|' if still is not None else '')]
    for (case, traj) in TABLES:
        rows: list[tuple[str, dict[str, float | None]]] = [
            ('paper (as printed)', dict(paper_values(case, traj, metric) or {}))]
        for name, results in sets.items():
            rows.append((name, {c: results.get((c, traj, case), {}).get(metric)
                                for c in CONTROLLERS}))
        for name, vals in rows:
            p = vals.get('proposed')
            imp = [improvement(p, vals.get(b)) for b in ('dbc', 'bsmcdo')]
            claims = text_claims(case, traj, metric) if name.startswith('paper') else None
            cells = [_pct(x) + (f' (text: {claims[b]:+.1f} %)' if claims else '')
                     for x, b in zip(imp, ('dbc', 'bsmcdo'), strict=True)]
            if still is not None:
                cells.append(_cell((still.get(traj) or {}).get(metric)))
            lines.append(f'| {case} | {traj} | {name} | '
                         + ' | '.join(_cell(vals.get(c)) for c in CONTROLLERS)
                         + ' | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'
