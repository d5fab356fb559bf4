"""mismatched_observer_node: the mismatched observer block (eha_common.blocks) as a ROS 2
node; its core is in ``eha_observers.blocks``."""

import sys

from eha_common.sampled_node import block_main

main = block_main('mismatched_observer')

if __name__ == '__main__':
    sys.exit(main())
