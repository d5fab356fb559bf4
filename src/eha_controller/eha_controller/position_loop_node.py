"""position_loop_node: the position loop block (eha_common.blocks) as a ROS 2 node; its core is in
``eha_controller.blocks``."""

import sys

from eha_common.sampled_node import block_main

main = block_main('position_loop')

if __name__ == '__main__':
    sys.exit(main())
