# Shared shell helpers for scripts/*: sourced, not run.
# The ROS Python modules live in Debian's interpreter: put /usr/bin first so that catkin, rostest and roslaunch
# never pick up another python3 from PATH.
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}"
export PYENV_VERSION=system
TIL_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
TIL_BUILD_DIR=${TIL_BUILD_DIR:-$TIL_ROOT/build}
export TIL_ROOT TIL_BUILD_DIR

# til_build [targets...]: configure (once) and build the package out of the source tree, installing missing
# Debian packages first.
til_build() {
  if ! command -v catkin_make >/dev/null 2>&1 || [ ! -f /usr/include/suitesparse/cholmod.h ]; then
    "$TIL_ROOT/scripts/install_deps" --no-venv >&2
  fi
  mkdir -p "$TIL_BUILD_DIR"
  # ccache (when installed) with paths relative to the checkout: rebuilds and other checkouts reuse objects.
  local launcher=()
  if command -v ccache >/dev/null 2>&1; then
    export CCACHE_BASEDIR="$TIL_ROOT"
    launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  fi
  if [ ! -f "$TIL_BUILD_DIR/CMakeCache.txt" ]; then
    cmake -S "$TIL_ROOT" -B "$TIL_BUILD_DIR" -DCMAKE_BUILD_TYPE=Release "${launcher[@]}" \
      -DCATKIN_DEVEL_PREFIX="$TIL_BUILD_DIR/devel" -DCATKIN_ENABLE_TESTING=OFF >"$TIL_BUILD_DIR/configure.log" 2>&1 \
      || { cat "$TIL_BUILD_DIR/configure.log" >&2; return 1; }
  fi
  local jobs; jobs=$(nproc 2>/dev/null || echo 2)
  if [ $# -gt 0 ]; then
    # Re-check the source globs first: a tool or test added since the last configure is otherwise an unknown target.
    cmake --build "$TIL_BUILD_DIR" --target cmake_check_build_system >&2
    cmake --build "$TIL_BUILD_DIR" -j"$jobs" --target "$@" >&2
  else
    cmake --build "$TIL_BUILD_DIR" -j"$jobs" >&2
  fi
}

# til_tool NAME ARGS...: build the offline tool NAME on demand and run it.
til_tool() {
  local name=$1; shift
  mkdir -p "$TIL_BUILD_DIR"
  til_build "$name" >/dev/null 2>"$TIL_BUILD_DIR/build.log" || { cat "$TIL_BUILD_DIR/build.log" >&2; return 1; }
  "$TIL_BUILD_DIR/devel/lib/toa_imu_localization/$name" "$@"
}

# til_python: the interpreter of the project's Python tools: $TIL_PYTHON, else the project's .venv, else Debian's.
til_python() {
  if [ -n "${TIL_PYTHON:-}" ]; then echo "$TIL_PYTHON"
  elif [ -x "$TIL_ROOT/.venv/bin/python3" ]; then echo "$TIL_ROOT/.venv/bin/python3"
  else echo /usr/bin/python3; fi
}

# til_arg FLAG ARGS...: the value given after FLAG in ARGS (the last one; empty if FLAG is absent).
til_arg() {
  local flag=$1 v=""; shift
  while [ $# -gt 0 ]; do
    [ "$1" = "$flag" ] && v=${2:-}
    shift
  done
  echo "$v"
}

# til_has FLAG ARGS...: true if FLAG is one of ARGS.
til_has() {
  local flag=$1; shift
  local x
  for x in "$@"; do [ "$x" = "$flag" ] && return 0; done
  return 1
}
