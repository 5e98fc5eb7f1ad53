# Sourced by ./run. Idempotent bootstrap of railvib's environment:
#   1. a supported CPython (3.10–3.13) and a C/C++ compiler,
#   2. .venv with exactly requirements.txt and railvib itself (editable),
#   3. the wheels' CMake paths fixed for this interpreter,
#   4. ros_ws built with colcon (railvib_msgs),
#   5. the environment (LD_LIBRARY_PATH, PYTHONPATH, AMENT_PREFIX_PATH) exported.
# Each step is skipped when the stamp of its inputs is unchanged.
ROOT="${ROOT:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)}"
VENV="$ROOT/.venv"
STAMPS="$VENV/.railvib-stamps"

_rv_die() { echo "railvib bootstrap: $*" >&2; exit 1; }
_rv_log() { [ -n "${RAILVIB_QUIET:-}" ] || echo "railvib bootstrap: $*" >&2; }
_rv_hash() { cat "$@" 2>/dev/null | sha256sum | cut -c1-32; }

_rv_pick_python() {
  local cand
  for cand in "${RAILVIB_PYTHON:-}" python3 python3.13 python3.12 python3.11 python3.10; do
    [ -n "$cand" ] || continue
    command -v "$cand" >/dev/null 2>&1 || continue
    if "$cand" -c 'import sys; sys.exit(0 if (3,10) <= sys.version_info[:2] <= (3,13) else 1)' 2>/dev/null; then
      echo "$cand"; return 0
    fi
  done
  return 1
}

if [ ! -x "$VENV/bin/python" ]; then
  PY="$(_rv_pick_python)" || _rv_die "no supported Python found: install CPython 3.10, 3.11, 3.12 or 3.13 (with venv) or set RAILVIB_PYTHON"
  command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || _rv_die "no C compiler found: install gcc (Debian/Ubuntu: apt install build-essential)"
  command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1 || _rv_die "no C++ compiler found: install g++ (Debian/Ubuntu: apt install build-essential)"
  command -v make >/dev/null 2>&1 || _rv_die "make not found: install make (Debian/Ubuntu: apt install build-essential)"
  _rv_log "creating $VENV with $("$PY" --version)"
  "$PY" -m venv "$VENV" || _rv_die "could not create a venv: install the venv module of $PY (Debian/Ubuntu: apt install python3-venv)"
  mkdir -p "$STAMPS"
fi
mkdir -p "$STAMPS"
PYVER="$("$VENV/bin/python" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')"
SITE="$VENV/lib/python$PYVER/site-packages"

# Steps 2 and 4 under a lock: two ./run calls at once must not install or build over each other.
if command -v flock >/dev/null 2>&1; then exec 9>"$STAMPS/lock"; flock 9; fi

# --- 2. Python packages -------------------------------------------------------
h_req="$(_rv_hash "$ROOT/requirements.txt" "$ROOT/constraints.lock" "$ROOT/pyproject.toml")"
if [ "$(cat "$STAMPS/requirements" 2>/dev/null)" != "$h_req" ]; then
  _rv_log "installing requirements.txt into .venv (first time: about a minute)"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$ROOT/requirements.txt" 2>&1 | grep -v "is ignored: it is neither" >&2 || true
  "$VENV/bin/python" -c 'import rclpy, numpy, scipy, mcap, rosbags' 2>/dev/null || _rv_die "pip install -r requirements.txt failed (see above)"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps -e "$ROOT" 2>&1 | grep -v "is ignored: it is neither" >&2 || true
  [ -x "$VENV/bin/railvib" ] || _rv_die "pip install -e . failed (see above)"
  "$VENV/bin/python" "$ROOT/scripts/fix_wheel_cmake.py" "$VENV" >/dev/null || _rv_die "fixing the wheels' CMake paths failed"
  echo "$h_req" > "$STAMPS/requirements"
  rm -f "$STAMPS/ros_ws"
fi

# --- 5. environment (needed by colcon too) ------------------------------------
RV_LIBS="$VENV/lib"
for d in "$SITE"/ros_*.libs; do [ -d "$d" ] && RV_LIBS="$RV_LIBS:$d"; done
INSTALL="$ROOT/ros_ws/install"
export VIRTUAL_ENV="$VENV"
export PATH="$VENV/bin:$PATH"
export LD_LIBRARY_PATH="$INSTALL/railvib_msgs/lib:$RV_LIBS${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export PYTHONPATH="$INSTALL/railvib_msgs/lib/python$PYVER/site-packages${PYTHONPATH:+:$PYTHONPATH}"
export AMENT_PREFIX_PATH="$INSTALL/railvib_msgs:$VENV"
export CMAKE_PREFIX_PATH="$VENV"
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export RAILVIB_ROOT="$ROOT"
unset PYTHONHOME

# --- 4. ros_ws -----------------------------------------------------------------
h_ws="$(cd "$ROOT" && find ros_ws/src -type f -not -name '*.pyc' | sort | xargs cat | sha256sum | cut -c1-32)-$h_req"
if [ "$(cat "$STAMPS/ros_ws" 2>/dev/null)" != "$h_ws" ] || [ ! -d "$INSTALL/railvib_msgs" ]; then
  command -v cmake >/dev/null 2>&1 || _rv_die "cmake not found (it should come from requirements.txt)"
  _rv_log "building ros_ws with colcon (about 30 s)"
  ( cd "$ROOT/ros_ws" && rm -rf build install log && \
    colcon build --event-handlers console_direct- --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$VENV/bin/python" \
      > "$STAMPS/colcon.log" 2>&1 ) || { tail -n 30 "$STAMPS/colcon.log" >&2; _rv_die "colcon build of ros_ws failed (full log: $STAMPS/colcon.log)"; }
  "$VENV/bin/python" -c 'import railvib_msgs.msg' 2>/dev/null || _rv_die "ros_ws built but railvib_msgs does not import (log: $STAMPS/colcon.log)"
  echo "$h_ws" > "$STAMPS/ros_ws"
fi
if command -v flock >/dev/null 2>&1; then flock -u 9; exec 9>&-; fi
