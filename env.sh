# Source this file (`source env.sh`) to use the HIRO workspace set up by `make setup`:
# it activates .venv (ROS 2 Jazzy from PyPI), makes the venv an ament prefix, sources the
# colcon install space, puts the `hiro` command on PATH, and keeps ROS discovery on this
# machine unless you already chose otherwise.
_hiro_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
if [ ! -f "$_hiro_root/.venv/bin/activate" ] || [ ! -f "$_hiro_root/install/setup.bash" ]; then
  echo "env.sh: the workspace is not set up yet; run 'make setup' in $_hiro_root first" >&2
  return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
source "$_hiro_root/.venv/bin/activate"
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$VIRTUAL_ENV:"*) ;;
  *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
# shellcheck disable=SC1091
source "$_hiro_root/install/setup.bash"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
case ":$PATH:" in
  *":$_hiro_root/bin:"*) ;;
  *) export PATH="$_hiro_root/bin:$PATH" ;;
esac
unset _hiro_root
