# shellcheck shell=bash
# Source me (bash): `source scripts/env.sh`. Makefile recipes source it too.
# Activates .venv, points the ROS package paths at the wheels inside it,
# sources ros_ws/install/setup.bash and puts the installed node executables
# (ros_ws/install/bifmorph_nodes/lib/bifmorph_nodes) on PATH, which is what
# `ros2 run bifmorph_nodes <name>` would run on a regular ROS 2 install.
# Run `make setup` first.

BIFMORPH_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export BIFMORPH_ROOT

if [ ! -x "$BIFMORPH_ROOT/.venv/bin/python" ] || [ ! -f "$BIFMORPH_ROOT/ros_ws/install/setup.bash" ]; then
    echo "scripts/env.sh: $BIFMORPH_ROOT is not set up yet; run \`make setup\` first" >&2
    return 1 2>/dev/null || exit 1
fi

# Activated once: activate starts with `deactivate`, which would put PATH back to what it
# was before the first activation and drop what was prepended since (a ros2 install's).
if [ "${VIRTUAL_ENV:-}" != "$BIFMORPH_ROOT/.venv" ]; then
    # shellcheck disable=SC1091
    VIRTUAL_ENV_DISABLE_PROMPT="${VIRTUAL_ENV_DISABLE_PROMPT:-1}" source "$BIFMORPH_ROOT/.venv/bin/activate"
fi

# The ROS wheels install their packages under the venv prefix (NOTES.md).
_bifmorph_prepend() {  # _bifmorph_prepend VAR DIR: put DIR first in VAR, once
    local value="${!1:-}"
    case ":$value:" in
        *":$2:"*) ;;
        *) export "$1=$2${value:+:$value}" ;;
    esac
}
_bifmorph_prepend AMENT_PREFIX_PATH "$VIRTUAL_ENV"
_bifmorph_prepend CMAKE_PREFIX_PATH "$VIRTUAL_ENV"

# colcon's setup scripts are not written for `set -u`.
case $- in *u*) _bifmorph_nounset=1; set +u ;; *) _bifmorph_nounset=0 ;; esac
# shellcheck disable=SC1091
source "$BIFMORPH_ROOT/ros_ws/install/setup.bash"
if [ "$_bifmorph_nounset" = 1 ]; then set -u; fi
unset _bifmorph_nounset

_bifmorph_prepend PATH "$BIFMORPH_ROOT/ros_ws/install/bifmorph_nodes/lib/bifmorph_nodes"
unset -f _bifmorph_prepend

export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# The stability analysis and identification solve many small (~160 x 160)
# eigen problems: on 2 shared cores, OpenBLAS threads make them 5-30x slower.
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
