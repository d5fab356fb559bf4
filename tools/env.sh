# Sourced by ./eha: puts the workspace's environment in place (venv, colcon overlay,
# AMENT_PREFIX_PATH including the venv prefix, Fast DDS on UDP so no /dev/shm files).
EHA_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
EHA_VENV=${EHA_VENV:-$EHA_ROOT/.venv}
export VIRTUAL_ENV="$EHA_VENV"
export PATH="$EHA_VENV/bin:$PATH"
# colcon's setup scripts reference unset variables; source them without nounset.
_eha_nounset=$([[ $- == *u* ]] && echo 1 || echo 0)
set +u
export COLCON_TRACE=
# shellcheck disable=SC1091
source "$EHA_ROOT/install/setup.bash"
[ "$_eha_nounset" = 1 ] && set -u
export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$EHA_VENV"
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
export FASTDDS_BUILTIN_TRANSPORTS=${FASTDDS_BUILTIN_TRANSPORTS:-UDPv4}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export MPLBACKEND=${MPLBACKEND:-Agg}
export EHA_ROOT
