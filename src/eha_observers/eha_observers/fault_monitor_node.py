"""fault_monitor_node: the fault monitor block (eha_common.blocks) as a ROS 2 node; its core
is in ``eha_observers.monitor``."""

import sys

from eha_common.sampled_node import block_main

main = block_main('fault_monitor')

if __name__ == '__main__':
    sys.exit(main())
