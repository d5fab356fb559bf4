"""eha report: its tables, verdicts and document from synthetic runs, and one short run of the
command itself (the document keeps its hand-written part)."""

import json
import math

import pytest
from eha_bringup.commands import report as R

from eha_bringup import comparison as C
from eha_common import registry

CTLS = tuple(c.name for c in registry.BUILTIN_CONTROLLERS)
#: eRMS of each controller in the synthetic tables: the paper's ordering among its three
ERMS = {'dbc': 0.3, 'bsmcdo': 0.2, 'proposed': 0.1, 'pidff': 0.05, 'adrc': 0.4}


def _m(erms, after=None):
    return {'erms': erms, 'ea': erms / 2, 'emax': erms * 3, 'u_max': 0.2, 'u_rms': 0.1,
            'clamped': 0.0, **({'erms_after': after} if after is not None else {})}


def _still():
    return {t: {'erms': 10.0, 'ea': 8.0, 'emax': 20.0} for t in registry.TRAJECTORIES}


def test_main_table_has_every_trajectory_the_motionless_piston_and_the_order():
    res = {}
    for t in registry.TRAJECTORIES:
        for k in C.MAIN_CASES:
            for c in CTLS:
                res[('main', 'ideal', c, t, k)] = _m(ERMS[c])
    md = C.main_table(res, 'ideal', _still())
    assert md.count('\n') == 2 + len(registry.TRAJECTORIES) * len(C.MAIN_CASES)
    assert '| multisine (held out) | case1 | 0.3000 / 0.1500 / 0.9000 |' in md
    assert '| 10.0000 / 8.0000 / 20.0000 | 0.04 | 0.2 | PID-FF < Proposed < BSMCDO < DBC < ' \
        'ADRC |' in md
    assert C.paper_order_holds({c: res[('main', 'ideal', c, 'vfs', 'case1')] for c in CTLS})
    res[('main', 'ideal', 'proposed', 'vfs', 'case1')] = {'diverged': 'x'}
    row = {c: res[('main', 'ideal', c, 'vfs', 'case1')] for c in CTLS}
    assert C.ordering(row)[-1] == 'proposed' and not C.paper_order_holds(row)
    assert 'diverged' in C.main_table(res, 'ideal', _still())


def test_fault_table_pairs_each_run_with_its_twin():
    res = {}
    for t in registry.PAPER_TRAJECTORIES:
        twins = {'dbc': 0.1, 'bsmcdo': 0.01, 'proposed': 0.05, 'pidff': 0.001, 'adrc': 0.1}
        after = {'dbc': 0.15, 'bsmcdo': 0.04, 'proposed': 0.09, 'pidff': 0.05, 'adrc': 0.2}
        for c in CTLS:
            res[('main', 'ideal', c, t, 'case1')] = _m(twins[c], twins[c])
            for k in C.fault_cases():
                res[('main', 'ideal', c, t, k)] = _m(1.0, after[c])
    md, best = C.fault_table(res, 'ideal')
    assert len(best) == len(C.fault_cases()) * len(registry.PAPER_TRAJECTORIES)
    # DBC degrades least (x1.5) though BSMCDO has the lowest post-fault error
    assert all(b[0] == 'dbc' and b[1] == pytest.approx(1.5) and b[2] == 'bsmcdo'
               for b in best.values())
    assert '0.1500 (x1.5)' in md and 'BSMCDO (0.0400)' in md


def test_fault_cases_and_onsets():
    cases = C.fault_cases()
    assert 'case1' not in cases and 'case2' not in cases and len(cases) >= 5
    assert C.onset_of('case1') == C.onset_of('case2') == 10.0
    assert C.ablation_profile(['ideal', 'realistic']) == 'realistic'
    assert C.ablation_profile(['ideal', 'realistic', 'bench']) == 'bench'


@pytest.mark.parametrize('on, off, word', [(0.5, 1.0, 'helps'), (1.5, 1.0, 'hurts'),
                                          (1.0, 1.0, 'does not help')])
def test_ablation_verdict(on, off, word):
    res = {}
    for t in registry.TRAJECTORIES:
        for k in C.MAIN_CASES:
            for s, d in ((0, 0.0), (1, 0.01)):
                res[('ablation', 'realistic', 'AC on', t, k, s)] = _m(on + d)
                res[('ablation', 'realistic', 'AC off', t, k, s)] = _m(off + d)
    md, verdict = C.ablation_summary(res, 'realistic', (0, 1))
    assert verdict.startswith(f'the actor-critic {word}')
    assert md.count('\n') == 2 + len(registry.TRAJECTORIES) * len(C.MAIN_CASES)


def test_report_runs_and_keeps_the_hand_written_notes(tmp_path):
    from eha_bringup import cli
    doc = tmp_path / 'comparison.md'
    doc.write_text(f'old generated text\n{R.MARKER}\nmy notes, kept\n')
    out = tmp_path / 'results'
    rc = cli.main(['report', '--out', str(out), '--doc', str(doc), '--profiles', 'ideal',
                   '--duration', '0.3', '--workers', '1', '--seeds', '0', '--no-faults',
                   '--no-tolerance'])
    assert rc == 0
    text = doc.read_text()
    assert 'old generated text' not in text and text.endswith(f'{R.MARKER}\nmy notes, kept\n')
    assert '| scurve (held out) | case2 |' in text and 'motionless piston' in text
    assert 'Result: the actor-critic' in text and '(text: -79.8 %)' in text
    assert (out / 'erms_ideal.png').stat().st_size > 0
    assert '](results/erms_ideal.png)' in text
    assert '\n- `tuned`: ' in text        # how the profile's gain set was tuned, from its file
    data = json.loads((out / 'report.json').read_text())
    n = len(registry.TRAJECTORIES) * len(C.MAIN_CASES)
    keys = [k for k in data['results'] if k.startswith('main|ideal|')]
    assert all(math.isfinite(data['results'][k]['erms']) for k in keys)
    assert len([k for k in data['results'] if k.startswith('printed|')]) == 12
    assert len(keys) == len(CTLS) * n


def test_report_refuses_a_training_seed(tmp_path, capsys):
    from eha_bringup import cli
    assert cli.main(['report', '--out', str(tmp_path), '--seeds', '1001']) == 2
    assert 'training seeds' in capsys.readouterr().err
    # every seed `eha tune --draws` can take, not only the default draws
    assert cli.main(['report', '--out', str(tmp_path), '--seeds', '1050']) == 2
    assert 'training seeds' in capsys.readouterr().err
