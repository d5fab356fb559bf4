"""The paper's Tables 2-3 as data, and the improvements computed as the paper does."""

import pytest

from eha_analysis import paper_tables as P


def test_table3_vfs_improvements_are_the_papers():
    v = P.paper_values('case2', 'vfs')
    assert P.improvement(v['proposed'], v['dbc']) == pytest.approx(-72.29, abs=0.01)
    assert P.improvement(v['proposed'], v['bsmcdo']) == pytest.approx(-48.42, abs=0.01)
    ea = P.paper_values('case2', 'vfs', 'ea')
    assert P.improvement(ea['proposed'], ea['dbc']) == pytest.approx(-79.8, abs=0.05)
    assert P.improvement(ea['proposed'], ea['bsmcdo']) == pytest.approx(-60.9, abs=0.05)


def test_side_by_side_rows():
    ours = {('dbc', 'vfs', 'case2'): {'erms': 2.0}, ('bsmcdo', 'vfs', 'case2'): {'erms': 1.0},
            ('proposed', 'vfs', 'case2'): {'erms': 0.5}}
    md = P.side_by_side({'mine': ours})
    assert '| case2 | vfs | mine | 2.0000 | 1.0000 | 0.5000 | -75.0 % | -50.0 % |' in md
    assert '| case2 | vfs | paper (as printed) | 0.1595 | 0.0857 | 0.0442 | -72.3 % (text: ' \
        '-73.9 %) | -48.4 % (text: -48.4 %) |' in md
    assert '| case1 | ramp | mine | - | - | - | - | - |' in md
    assert md.count('\n') == 2 + 4 * 2
