"""End to end: the five nodes in lockstep, recorded by the recorder, scored from the bag."""

import math
import warnings

import pytest
from eha_analysis.bag import load_bag

from eha_analysis import runs, scoring
from eha_bringup import bringup, engine, scenarios
from eha_common import topics as node_io

DURATION = 2.5
STEPS = int(round(DURATION / 1e-3))


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    bags = tmp_path_factory.mktemp('e2e')
    outcome = bringup.run_scenario('proposed', 'vfs', 'case2', duration=DURATION,
                                   bags_dir=str(bags), bag_name='proposed_vfs_case2',
                                   progress=False)
    assert outcome.returncode == 0, outcome.message
    assert outcome.bag_path is not None and outcome.bag_path.is_dir()
    return outcome.bag_path


def test_one_message_per_sampled_topic_per_step(recorded):
    for reader in ('rosbags', 'mcap'):
        with warnings.catch_warnings():
            warnings.simplefilter('error')  # finalized, complete: no warning at all
            data = load_bag(recorded, reader=reader)
        assert data.finalized and data.missing == []
        for topic in node_io.SAMPLED_TOPICS:
            assert data.counts[topic] == STEPS, topic
            assert data.metadata_counts[topic] == STEPS, topic
            t = data.series[topic]['t']
            assert t == pytest.approx([k * 1e-3 for k in range(STEPS)], abs=1e-12), topic
        assert data.diagnostics, 'the plant\'s /diagnostics were recorded'
    score = scoring.score_bag(recorded)[0]
    assert (score['controller'], score['trajectory'], score['case']) == \
        ('proposed', 'vfs', 'case2')
    assert score['timing'].get('steps') == STEPS


def test_bag_scores_equal_the_in_process_engine(recorded):
    score = scoring.score_bag(recorded)[0]
    result = engine.run_in_process('proposed', scenarios.get_scenario('vfs', 'case2'),
                                   duration=DURATION)
    expected = result.metrics()
    for window in ('full', 'from_1s'):
        for key in ('erms', 'ea', 'emax'):
            got, want = score['tracking'][window][key], expected[window][key]
            assert math.isfinite(got)
            assert abs(got - want) <= 1e-9, (window, key, got, want)


def test_recorded_bag_streams_to_the_in_memory_scores(recorded):
    """A real recording (the nodes' signed layout, the recorder's chunks and message
    indexes) scores the same streamed and in memory (the synthetic shapes:
    test/recording/test_streaming.py)."""
    from test_streaming import assert_same_scores, in_memory
    score, run = scoring.score_stream(recorded)
    assert isinstance(run, runs.StreamedRun) and score['samples'] == STEPS
    assert_same_scores(score, in_memory(recorded))


def test_the_bag_keeps_every_sample_with_its_tag_blanked(recorded):
    """The run's nodes sign every sample (the bringup gives them a run key); the bag keeps
    each one in the nodes' own layout with the blank tag (docs/scale.md): stamp and values
    as published, readable by the fixed-layout decoder."""
    from eha_analysis import bag as bagmod
    blank = node_io.BLANK_TAG.encode()
    seen = 0
    for topic, _type, _t, raw in bagmod.iter_raw(recorded, node_io.SAMPLED_TOPICS, 'mcap'):
        assert node_io.fixed_layout(topic, raw) is not None, topic
        assert raw[16:16 + node_io.TAG_LEN] == blank, topic
        seen += 1
    assert seen == STEPS * len(node_io.SAMPLED_TOPICS)
