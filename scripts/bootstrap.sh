#!/usr/bin/env bash
# Sets up what is missing and skips what is current: the venv with the pinned
# packages (requirements.txt), then a colcon build of the workspace (src/).
# Source it (`. scripts/bootstrap.sh`) to get the environment in the caller;
# the Makefile does that for every target.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STAMPS="$ROOT/.stamps"
mkdir -p "$STAMPS"

req_hash="$(sha256sum "$ROOT/requirements.txt" | cut -c1-16)"
if [[ ! -x "$VENV/bin/python" || "$(cat "$STAMPS/venv" 2>/dev/null)" != "$req_hash" ]]; then
  echo "[bootstrap] creating venv with pinned packages (first run: about 1-2 min)" >&2
  python3.11 -m venv "$VENV"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$ROOT/requirements.txt"
  echo "$req_hash" > "$STAMPS/venv"
  rm -f "$STAMPS/build"
fi

# shellcheck disable=SC1091
set +u; source "$VENV/bin/activate"; set -u
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp

# Rebuild when any file under src/ changed since the last build (or was added/removed).
src_hash="$(cd "$ROOT" && find src -type f -not -path '*/__pycache__/*' -printf '%P %T@ %s\n' | sort | sha256sum | cut -c1-16)"
if [[ ! -f "$ROOT/install/setup.bash" || "$(cat "$STAMPS/build" 2>/dev/null)" != "$src_hash" ]]; then
  echo "[bootstrap] colcon build of src/ (about 20 s)" >&2
  (cd "$ROOT" && colcon --log-base log build --symlink-install --event-handlers console_cohesion- \
      --cmake-args -DPython3_EXECUTABLE="$VIRTUAL_ENV/bin/python" -DBUILD_TESTING=OFF >"$STAMPS/build.log" 2>&1) \
    || { echo "[bootstrap] colcon build failed; see $STAMPS/build.log" >&2; tail -40 "$STAMPS/build.log" >&2; exit 1; }
  echo "$src_hash" > "$STAMPS/build"
fi

set +u; source "$ROOT/install/setup.bash"; set -u
export EBRAKE_ROOT="$ROOT"
