#!/usr/bin/env bash
# Source it (`. scripts/bootstrap.sh`): runs scripts/setup.sh (venv and build, only what is
# missing or out of date), then puts the venv, the ROS prefix of the wheels and install/ in
# the caller's environment. The Makefile does that for every target.
_ebrake_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$_ebrake_root/scripts/setup.sh" || return 1 2>/dev/null || exit 1
# shellcheck disable=SC1091
source "$_ebrake_root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
# shellcheck disable=SC1091
source "$_ebrake_root/install/setup.bash"
export EBRAKE_ROOT="$_ebrake_root"
unset _ebrake_root
