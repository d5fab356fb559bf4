"""Republish a recorded bag with its recorded timing (the raw CDR as recorded; with a run
key, the samples signed again).

Messages go out in recorded log-time order, spaced by their recorded log times divided by
--rate; --clock also publishes /clock from the recorded time; --topics filters. With
``EHA_RUN_KEY`` set (the key of the run it feeds) every sample is signed with it, so that
run's nodes accept it (a bag keeps blank tags: eha_bringup.replay).
"""

import argparse
import os
import signal
import sys

import rclpy
from eha_analysis.bag import BagError

from eha_bringup.commands import UsageError
from eha_bringup.replay import load_messages, replay
from eha_common import topics as node_io


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='playback speed factor (default 1.0; 2 = twice as fast)')
    parser.add_argument('--topics', nargs='+', metavar='T', help='replay only these topics')
    parser.add_argument('--clock', action='store_true',
                        help='publish /clock from the recorded time')
    parser.add_argument('--loop', nargs='?', const='yes', default='no', choices=('yes', 'no'),
                        help='start over at the end (default: no)')
    parser.add_argument('--wait-subscribers', type=float, default=0.0, metavar='S',
                        help='wait up to S seconds for a subscriber on every topic first')
    parser.add_argument('--quiet', action='store_true', help='no summary line')


def run(args: argparse.Namespace) -> int:
    if not args.rate > 0:
        raise UsageError(f'--rate must be > 0, got {args.rate}')
    try:       # the run the replay feeds: its nodes accept samples signed with its key
        key = node_io.run_key(os.environ.get(node_io.KEY_ENV, ''))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        messages = load_messages(args.bag, args.topics)
    except BagError as exc:
        raise UsageError(str(exc)) from None
    stop = {'flag': False}

    def on_signal(signum: int, frame: object) -> None:
        stop['flag'] = True
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    previous = signal.signal(signal.SIGINT, on_signal), signal.signal(signal.SIGTERM, on_signal)
    node = rclpy.create_node('eha_replay')
    try:
        sent = replay(node, messages, rate=args.rate, clock=args.clock,
                      loop=args.loop == 'yes', wait_subscribers=args.wait_subscribers,
                      should_stop=lambda: stop['flag'], key=key)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        signal.signal(signal.SIGINT, previous[0])
        signal.signal(signal.SIGTERM, previous[1])
    if not args.quiet:
        topics = list(messages.topics)
        print(f'eha replay: published {sent} messages on {len(topics)} topics'
              + (' (interrupted)' if stop['flag'] else ''), file=sys.stderr)
    return 130 if stop['flag'] else 0
