"""Parameters owned once (issue #7) and named refusals (issue #11): a gain set on a node that
does not use it fails, and the reason names the parameter and the node."""

import random

import pytest


@pytest.fixture
def context():
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=random.randint(150, 230))
    yield ctx
    ctx.try_shutdown()


@pytest.mark.parametrize('block, owned, foreign', [
    ('position_loop', 'gains.k1', 'gains.k3'),
    ('force_loop', 'gains.k3', 'gains.k1'),
    ('mismatched_observer', 'gains.kappa1', 'gains.kappa2'),
    ('matched_observer', 'gains.kappa2', 'gains.kappa1'),
])
def test_a_gain_is_declared_only_where_it_is_used(context, block, owned, foreign):
    from eha_common.sampled_node import SampledNode
    from rclpy.parameter import Parameter
    node = SampledNode(block, context=context)
    try:
        ok = node.set_parameters_atomically([Parameter(owned, value=30.0)])
        assert ok.successful, ok.reason
        assert node.params[owned] == 30.0          # applied (post-set callback)
        bad = node.set_parameters_atomically([Parameter(foreign, value=30.0)])
        assert not bad.successful
        assert repr(foreign) in bad.reason and f'/{block}' in bad.reason, bad.reason
        nan = node.set_parameters_atomically([Parameter(owned, value=float('nan'))])
        assert not nan.successful and node.params[owned] == 30.0   # nothing changed
    finally:
        node.destroy_node()


def test_undeclared_parameter_on_the_plant_is_named(context):
    from eha_plant.plant_node import PlantNode
    from rclpy.parameter import Parameter
    node = PlantNode(context=context)
    try:
        res = node.set_parameters_atomically([Parameter('gains.k1', value=1.0)])
        assert not res.successful and "'gains.k1'" in res.reason and '/plant' in res.reason
    finally:
        node.destroy_node()
