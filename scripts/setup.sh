#!/usr/bin/env bash
# Sets up what is missing and skips what is current: the venv with the pinned packages
# (requirements.txt), then a colcon build of the workspace (src/). Run, not sourced, so that
# any failing step stops it; scripts/bootstrap.sh runs it and then sets up the environment.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STAMPS="$ROOT/.stamps"
mkdir -p "$STAMPS"

req_hash="$(sha256sum "$ROOT/requirements.txt" | cut -c1-16)"
if [[ ! -x "$VENV/bin/python" || "$(cat "$STAMPS/venv" 2>/dev/null)" != "$req_hash" ]]; then
  echo "[setup] creating venv with the pinned packages (first run: about 2 min)" >&2
  rm -f "$STAMPS/venv" "$STAMPS/build"
  python3.11 -m venv "$VENV"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$ROOT/requirements.txt"
  echo "$req_hash" > "$STAMPS/venv"
fi

# Rebuild when any file under src/ changed since the last build (or was added/removed), or the estimator
# kernels' opt-in flag did. The build itself compiles the estimator's C kernels (its setup.py), in place
# beside their sources with --symlink-install: that library is output, not input.
src_hash="$(cd "$ROOT" && { find src -type f -not -path '*/__pycache__/*' -not -name '_mc_kernel*.so' \
  -printf '%P %T@ %s\n'; echo "EBRAKE_KERNEL_NATIVE=${EBRAKE_KERNEL_NATIVE:-}"; } | sort | sha256sum | cut -c1-16)"
if [[ ! -f "$ROOT/install/setup.bash" || "$(cat "$STAMPS/build" 2>/dev/null)" != "$src_hash" ]]; then
  echo "[setup] colcon build of src/ (about 20 s)" >&2
  rm -f "$STAMPS/build"
  # A symlink-install build keeps links to source files; one to a file since moved or deleted stops colcon.
  if [[ -d "$ROOT/build" ]]; then find "$ROOT/build" -xtype l -delete; fi
  export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" PATH="$VENV/bin:$PATH"
  if ! (cd "$ROOT" && colcon --log-base log build --symlink-install --event-handlers console_cohesion- \
      --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF >"$STAMPS/build.log" 2>&1); then
    echo "[setup] colcon build failed; see $STAMPS/build.log" >&2
    tail -40 "$STAMPS/build.log" >&2
    exit 1
  fi
  if grep -q 'building extension "ebrake_estimator._mc_kernel" failed' "$STAMPS/build.log"; then
    echo "[setup] the estimator's C kernels did not compile (no C compiler?): it runs its numpy path," \
      "same results, slower; see $STAMPS/build.log" >&2
  fi
  echo "$src_hash" > "$STAMPS/build"
fi

