"""The comparison report built from synthetic bags (the run loop is covered end to end)."""

import csv
import io
import json

from conftest import eha
from synth import make_bag

from eha_analysis import report, scoring


def _bags(tmp_path):
    paths = []
    scales = {'proposed': 1.0, 'bsmcdo': 2.0, 'dbc': 4.0}
    for traj in ('vfs', 'ramp'):
        for ctl, scale in scales.items():
            if traj == 'ramp' and ctl == 'proposed':
                scale = 3.0  # bsmcdo wins the ramp
            p = tmp_path / 'bags' / f'{ctl}_{traj}_case2'
            make_bag(p, n=1500, controller=ctl, trajectory=traj, case='case2', scale=scale,
                     t_fault=1.2)
            paths.append(p)
    return paths


def test_compare_report_from_bags(tmp_path):
    paths = _bags(tmp_path)
    out = tmp_path / 'report'
    r = eha('compare', '--out', out, '--bags', *paths)
    assert r.returncode == 0, r.stderr
    md = (out / 'report.md').read_text()
    assert '- case2 / vfs: **proposed** wins' in md
    assert '- case2 / ramp: **bsmcdo** wins' in md
    assert '50.0% below the runner-up bsmcdo' in md  # vfs: 1x vs 2x the same error
    assert 'Wins by eRMS (t >= 1 s): proposed 1/2, bsmcdo 1/2' in md or \
        'Wins by eRMS (t >= 1 s): bsmcdo 1/2, proposed 1/2' in md
    rows = list(csv.reader(io.StringIO((out / 'table.csv').read_text())))
    assert rows[0] == ['case', 'trajectory', 'metric', 'dbc', 'bsmcdo', 'proposed']
    assert [r_[:3] for r_ in rows[1:4]] == [['case2', 'vfs', 'eRMS [mm]'],
                                            ['case2', 'vfs', 'ea [mm]'],
                                            ['case2', 'vfs', 'emax [mm]']]
    scores = json.loads((out / 'scores.json').read_text())
    assert len(scores) == 6
    figs = sorted(p.name for p in (out / 'figures').glob('*.png'))
    assert len(figs) == 8 and 'ramp_case2_error.png' in figs
    for name in figs:
        assert f'figures/{name}' in md
    # next to the paper's Table 3: ours from the bags, the improvement computed as the paper's
    side = md.split("## Next to the paper's Tables 2-3")[1].split('## Per run')[0]
    assert '| case2 | vfs | paper (as printed) | 0.1595 | 0.0857 | 0.0442 | -72.3 % ' in side
    ours = {s_['controller']: s_['tracking']['full']['erms'] for s_ in scores
            if s_['trajectory'] == 'vfs'}
    imp = 100 * (ours['proposed'] - ours['dbc']) / ours['dbc']
    assert f'| case2 | vfs | this report | {ours["dbc"]:.4f} | {ours["bsmcdo"]:.4f} | ' \
        f'{ours["proposed"]:.4f} | {imp:+.1f} % |' in side
    assert '| case1 | vfs | this report | - | - | - |' in side


def test_summary_lines_direct(tmp_path):
    paths = _bags(tmp_path)[:3]
    scores = [scoring.score_bag(p)[0] for p in paths]
    lines = report.summary_lines(scores)
    assert lines[0].startswith('- case2 / vfs: **proposed** wins')


def test_compare_bad_bag_exits_2(tmp_path):
    r = eha('compare', '--out', tmp_path / 'r', '--bags', tmp_path / 'missing')
    assert r.returncode == 2 and 'missing' in r.stderr
