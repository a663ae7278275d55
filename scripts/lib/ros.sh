# ROS helpers for scripts/* (sourced after common.sh, before any `set -u`).
# til_ros_env: build the ROS targets on demand and source the devel space (ROS_PACKAGE_PATH, node binaries).
til_ros_env() {
  mkdir -p "$TIL_BUILD_DIR"
  til_build estimator_node toa_generator_node euroc_to_bag make_synthetic evaluate >/dev/null \
    2>"$TIL_BUILD_DIR/build_ros.log" || { cat "$TIL_BUILD_DIR/build_ros.log" >&2; return 1; }
  # shellcheck disable=SC1091
  source "$TIL_BUILD_DIR/devel/setup.bash"
  export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}"
  export ROSCONSOLE_STDOUT_LINE_BUFFERED=1
}
# til_free_port: a free TCP port for a private ROS master (so that runs never meet another master).
til_free_port() {
  /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()'
}
# til_private_master: point ROS_MASTER_URI at a fresh port; roslaunch -p "$TIL_ROS_PORT" starts the master there.
til_private_master() {
  TIL_ROS_PORT=$(til_free_port)
  export TIL_ROS_PORT ROS_MASTER_URI="http://127.0.0.1:$TIL_ROS_PORT"
  export ROS_LOG_DIR="${ROS_LOG_DIR:-$TIL_BUILD_DIR/ros_log}"
}
# til_test_roscore DIR: for the tests: a private master (til_private_master) with roscore running in the background
# (its log DIR/roscore.log), stopped and DIR removed at exit (kept with TIL_KEEP_TMP set); returns once it answers.
til_test_roscore() {
  local dir=$1
  til_private_master
  roscore -p "$TIL_ROS_PORT" >"$dir/roscore.log" 2>&1 &
  TIL_ROSCORE_PID=$!
  # shellcheck disable=SC2064
  trap "kill -INT $TIL_ROSCORE_PID 2>/dev/null; wait $TIL_ROSCORE_PID 2>/dev/null; [ -n \"\${TIL_KEEP_TMP:-}\" ] || rm -rf '$dir'" EXIT
  local i
  for i in $(seq 50); do rosparam list >/dev/null 2>&1 && break; sleep 0.2; done
}
# til_need_rviz: install RViz and the screenshot tools if missing.
til_need_rviz() {
  if ! command -v rviz >/dev/null 2>&1 || ! command -v Xvfb >/dev/null 2>&1 || [ ! -x /usr/bin/import ]; then
    "$TIL_ROOT/scripts/install_deps" --with-rviz --no-venv >&2
  fi
}
