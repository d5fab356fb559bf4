"""``eha_system``: the composed layout, every block of the table (and optionally the
recorder) as separate rclpy nodes in one process, spun by one hot loop.

The nodes exchange every signal over the same topics with the same QoS as in the
``processes`` layout; between the nodes of this process the samples go in-process
(eha_common.intra, as rclcpp's intra-process communication), and over DDS to every reader in
another process, so ``ros2 topic echo``, a recorder in another process or a replacement
node in another process all still see and can take part (``--exclude force_loop`` leaves
the force loop to another process; ``--no-intra`` sends everything through DDS). The
recorder's bag is written by a child process (eha_analysis.bag_process). Parameters come
from the process's ``--ros-args`` like a component container's: ``--params-file`` sections by
node name, ``-p`` for all nodes.

    ros2 run eha_bringup eha_system [--record] [--exclude BLOCK ...] [--no-intra] --ros-args
        --params-file plant.yaml --params-file gains.yaml --params-file scenario.yaml

Exits when the plant's run is over (the recorder, if any, drains and finalises its bag
first) with the highest exit code of its nodes; 2 for a bad parameter.
"""

import argparse
import sys
from collections.abc import Collection, Sequence

from eha_analysis.bag import BagError
from eha_common.intra import IntraProcess
from eha_common.node_process import run
from eha_common.params import ParameterError
from eha_common.sampled_node import SampledNode
from eha_plant.plant_node import PlantNode
from rclpy.utilities import remove_ros_args

from eha_bringup.recorder_node import Recorder
from eha_common import blocks


def local_topics(record: bool = False, exclude: Collection[str] = ()) -> list[str]:
    """The topics a node of the composed process writes (delivered in-process)."""
    held = [b for b in blocks.BLOCKS if b.name not in exclude] + ([blocks.RECORDER] if record
                                                                  else [])
    return [t for b in held for t in b.outputs]


def make_nodes(record: bool = False, exclude: Collection[str] = (),
               intra: bool = True) -> list[PlantNode | SampledNode | Recorder]:
    """The nodes of the process; ``intra``: in-process delivery (eha_common.intra) between
    them, else every sample goes through DDS as between processes."""
    bus = IntraProcess(local_topics(record, exclude)) if intra else None
    nodes: list[PlantNode | SampledNode | Recorder] = []
    for b in blocks.BLOCKS:
        if b.name in exclude:
            continue
        nodes.append(PlantNode(intra=bus) if b is blocks.PLANT else SampledNode(b.name,
                                                                                 intra=bus))
    if record:
        recorder = Recorder(intra=bus)
        recorder.shares_process = True
        nodes.append(recorder)
    return nodes


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    ap = argparse.ArgumentParser(prog='eha_system', description=__doc__.split('\n\n')[0])
    ap.add_argument('--record', action='store_true', help='run the recorder in this process')
    ap.add_argument('--exclude', nargs='*', default=[], choices=[b.name for b in blocks.BLOCKS],
                    metavar='BLOCK', help='blocks another process provides')
    ap.add_argument('--no-intra', action='store_true',
                    help='deliver between the nodes of the process through DDS too (by '
                         'default in-process, as rclcpp intra-process communication)')
    args = ap.parse_args(remove_ros_args(argv)[1:])
    return run(lambda: make_nodes(args.record, args.exclude, not args.no_intra), argv,
               name='eha_system',
               startup_errors=(ParameterError, BagError))


if __name__ == '__main__':
    sys.exit(main())
