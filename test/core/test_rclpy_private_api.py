"""rclpy's private API (issue 22): used in eha_common.hot_loop only, and only with the rclpy
release it was checked against (hot_loop.RCLPY_VERSION, read here from the installed
package's metadata), so that an rclpy upgrade fails here with what to re-check instead of
somewhere in a node at 1 kHz."""

import ast
import importlib.metadata
import re
from pathlib import Path

import pytest
import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from sensor_msgs.msg import JointState

from eha_common import hot_loop

ROOT = Path(__file__).resolve().parents[2]
HOME = ROOT / 'src' / 'eha_common' / 'eha_common' / 'hot_loop.py'
#: what counts as private API: the C extension's module, a subscription's handle
PRIVATE_MODULES = ('rclpy.impl', 'rclpy._rclpy')
PRIVATE_ATTRIBUTES = ('take_message', 'handle')
RECHECK = ('rclpy.impl.implementation_singleton.rclpy_implementation.WaitSet(n_subs, 0, 0, 0, '
           '0, 0, context.handle) with clear_entities / add_subscription / wait / '
           'get_ready_entities, .RCLError, Subscription.handle.take_message(msg_type, raw) '
           '-> (msg, info) or None, Subscription.handle.pointer')


def test_installed_rclpy_is_the_release_the_private_api_was_checked_against():
    dist, pinned = hot_loop.RCLPY_VERSION
    installed = importlib.metadata.version(dist)
    assert installed == pinned, (
        f'rclpy changed: {dist} {installed} is installed, eha_common.hot_loop uses rclpy\'s '
        f'private API as of {dist} {pinned}. Re-check against the new release: {RECHECK}; '
        f'then set hot_loop.RCLPY_VERSION = ({dist!r}, {installed!r}).')


def test_the_lock_file_pins_that_release():
    dist, pinned = hot_loop.RCLPY_VERSION
    lock = (ROOT / 'requirements.lock').read_text()
    found = re.findall(rf'^{re.escape(dist)}==(\S+)', lock, re.MULTILINE)
    assert found == [pinned], (f'requirements.lock pins {dist} at {found}, '
                               f'hot_loop.RCLPY_VERSION says {pinned}')


def _private_uses(path):
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and \
                node.module.startswith(PRIVATE_MODULES):
            yield node.lineno, node.module
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith(PRIVATE_MODULES):
                    yield node.lineno, alias.name
        elif isinstance(node, ast.Attribute) and node.attr in PRIVATE_ATTRIBUTES:
            yield node.lineno, node.attr


def test_the_private_api_is_used_in_one_module():
    sources = [p for p in sorted((ROOT / 'src').glob('*/*/**/*.py'))
               if '/build/' not in str(p) and p.name != 'setup.py']
    assert HOME in sources
    assert list(_private_uses(HOME)), 'hot_loop.py uses no private API: update this test'
    elsewhere = [f'{p.relative_to(ROOT)}:{line} {what}' for p in sources if p != HOME
                 for line, what in _private_uses(p)]
    assert not elsewhere, (f'rclpy private API outside eha_common.hot_loop (call its take / '
                           f'drain instead): {elsewhere}')


@pytest.fixture
def node():
    context = rclpy.Context()
    rclpy.init(context=context)
    n = rclpy.create_node('private_api_probe', context=context)
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.shutdown(context=context)


def test_the_private_api_behaves_as_the_hot_loop_expects(node):
    """What the loop calls exists and answers as it relies on (an empty reader: nothing
    ready, nothing taken), for the installed release."""
    got = []
    sub = node.create_subscription(JointState, '/eha/private_api_probe', got.append, 10,
                                   raw=True)
    assert isinstance(sub.handle.pointer, int)
    assert issubclass(_rclpy.RCLError, Exception)
    ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    ws.clear_entities()
    ws.add_subscription(sub.handle)
    ws.wait(0)
    assert list(ws.get_ready_entities('subscription')) == []
    assert hot_loop.take(sub) is None
    assert hot_loop.take(sub, guarded=True) is None
    hot_loop.drain(sub)
    assert got == []
    pub = node.create_publisher(JointState, '/eha/private_api_probe', 10)
    msg = JointState()
    msg.name = ['probe']
    pub.publish(msg)
    for _ in range(200):                  # delivery is asynchronous (DDS)
        ws.clear_entities()
        ws.add_subscription(sub.handle)
        ws.wait(10_000_000)
        if list(ws.get_ready_entities('subscription')) == [sub.handle.pointer]:
            break
    else:
        pytest.fail('the published probe never became ready in the wait set')
    hot_loop.drain(sub)
    assert len(got) == 1 and isinstance(got[0], bytes)
