#!/usr/bin/env bash
# The package from an install space alone: copies the source into a catkin workspace (src/), runs
# `catkin_make install` (ccache, -j2, without the tests), hides the source and the build, and then, with only
# install/setup.bash sourced (a clean environment: no devel space, no source tree on ROS_PACKAGE_PATH):
#   - rospack finds the package in install/share, with its launch files, config, RViz config, nodelet plugins and
#     the embedded EuRoC V1_01 files;
#   - the installed euroc_to_bag writes the first 15 s of the installed V1_01 files as a bag;
#   - demo.launch headless:=true (both nodes) and euroc_nodelets.launch headless:=true (both nodelets in one
#     manager) each play it and write metrics.json with a finite ATE and exit code 0.
# The workspace is /tmp/til_install_space_<hash of the source path> (TIL_INSTALL_SPACE_WS overrides it), kept between
# runs, so that a rerun only rebuilds what changed (a fixed path also lets ccache reuse objects: the compiled-in
# source paths are part of the command lines).
# Opt-in (TIL_TEST_INSTALL_SPACE=1), as it rebuilds the whole package: measured on the shared 2-core machine, the
# first run (cold workspace and ccache) took 860 s, of which 830 s building; a rerun takes 58 s (26 s building). Without it the
# test is skipped (exit 77, reported by ctest as skipped).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
source "$root/scripts/lib/common.sh"
fail() { echo "test_install_space: FAIL: $*" >&2; exit 1; }
if [ "${TIL_TEST_INSTALL_SPACE:-0}" != 1 ]; then
  echo "test_install_space: SKIP: opt-in, it rebuilds the package in a catkin workspace (first run about 14 min on"
  echo "  2 shared cores, reruns about 1 min): TIL_TEST_INSTALL_SPACE=1 scripts/test -R test_install_space"
  exit 77
fi
# Outside the source tree: roslaunch finds a launch file by searching the whole package directory, so a copy of
# the package inside it (build/...) would make every `roslaunch toa_imu_localization X.launch` ambiguous.
ws="${TIL_INSTALL_SPACE_WS:-${TMPDIR:-/tmp}/til_install_space_$(printf '%s' "$root" | md5sum | cut -c1-8)}"
case "$ws/" in "$root"/*) fail "the workspace $ws must not be inside the source tree $root" ;; esac
t0=$(date +%s)
mkdir -p "$ws"
# A source tree that was hidden by an interrupted run comes back before the copy.
[ -d "$ws/src.hidden" ] && mv "$ws/src.hidden" "$ws/src"
[ -d "$ws/build.hidden" ] && mv "$ws/build.hidden" "$ws/build"
rm -rf "$ws/install" "$ws/src/toa_imu_localization" "$ws/out"
mkdir -p "$ws/src/toa_imu_localization" "$ws/out"
# The working tree without build outputs, results and the virtual environment (tar keeps the modification times,
# so that an unchanged file is not recompiled).
tar -C "$root" --exclude=./.git --exclude='./build*' --exclude=./.venv --exclude=./results --exclude=./out \
  -cf - . | tar -C "$ws/src/toa_imu_localization" -xf -
restore() {
  [ -d "$ws/src.hidden" ] && mv "$ws/src.hidden" "$ws/src"
  [ -d "$ws/build.hidden" ] && mv "$ws/build.hidden" "$ws/build"
  [ -n "${pid:-}" ] && kill -INT "$pid" 2>/dev/null || true
}
trap restore EXIT
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
echo "test_install_space: catkin_make install in $ws (log: $ws/out/build.log)"
(
  cd "$ws"
  CCACHE_BASEDIR="$ws" catkin_make install -DCMAKE_BUILD_TYPE=Release -DTIL_BUILD_TESTS=OFF \
    -DCATKIN_ENABLE_TESTING=OFF "${launcher[@]}" -j2 >"$ws/out/build.log" 2>&1
) || { tail -40 "$ws/out/build.log" >&2; fail "catkin_make install failed"; }
t_build=$(( $(date +%s) - t0 ))
echo "test_install_space: built and installed in ${t_build} s"
mv "$ws/src" "$ws/src.hidden"
mv "$ws/build" "$ws/build.hidden"
rm -rf "$ws/devel"

source "$root/scripts/lib/ros.sh"
til_private_master
# Only the install space: a clean environment with install/setup.bash sourced.
run() {
  env -i HOME="$HOME" PATH=/usr/bin:/bin ROS_MASTER_URI="$ROS_MASTER_URI" ROS_LOG_DIR="$ws/out/ros_log" \
    ROS_HOME="$ws/out/ros_home" ROSCONSOLE_STDOUT_LINE_BUFFERED=1 PYENV_VERSION=system \
    bash -c 'source "$1/install/setup.bash" && shift && "$@"' _ "$ws" "$@"
}
share=$(run rospack find toa_imu_localization) || fail "rospack does not find the package from install/setup.bash"
[ "$share" = "$ws/install/share/toa_imu_localization" ] || fail "rospack finds '$share', not the install space"
for f in launch/demo.launch launch/euroc.launch launch/euroc_nodelets.launch launch/estimator.launch \
         launch/toa_generator.launch config/estimator.yaml config/toa_generator.yaml config/base_stations.yaml \
         config/scenarios/mmmagic_indoor_los.yaml rviz/toa_imu_localization.rviz nodelet_plugins.xml \
         data/euroc_V1_01_easy/imu0.csv data/euroc_V1_01_easy/groundtruth.csv; do
  [ -f "$share/$f" ] || fail "$f is not installed"
done
for e in estimator_node toa_generator_node pf_node eskf_node euroc_to_bag make_synthetic evaluate; do
  [ -x "$ws/install/lib/toa_imu_localization/$e" ] || fail "executable $e is not installed"
done
[ -f "$ws/install/lib/libtil_nodelets.so" ] || fail "the nodelet library is not installed"
run rospack plugins --attrib=plugin nodelet | grep -q "^toa_imu_localization $share/nodelet_plugins.xml" \
  || fail "the nodelet plugins are not exported from the install space"

bag="$ws/out/v101_15s.bag"
run rosrun toa_imu_localization euroc_to_bag "$share/data/euroc_V1_01_easy" "$bag" --duration 15 >/dev/null \
  || fail "the installed euroc_to_bag on the installed V1_01 files"

check() {  # check NAME DIR LOG: metrics.json with a finite ATE and exit code 0
  /usr/bin/python3 - "$1" "$2/metrics.json" "$3" <<'PY' || fail "$1: see $3"
import json, math, sys
name, path, log = sys.argv[1:]
try:
    m = json.load(open(path))
except Exception as e:
    sys.exit("%s: no metrics.json (%s)" % (name, e))
ate, ate_on = m.get("ate_smoothed_m"), m.get("ate_online_m")
# The first 15 s of V1_01 with 5 mmMAGIC BSs in paper mode: about 0.1-0.2 m (the whole flight gives 0.137 m
# smoothed); 0.5 m only catches a broken run (no ranges, no initialisation), not a worse estimate.
ok = ate is not None and math.isfinite(ate) and ate < 0.5 and math.isfinite(ate_on)
ok = ok and m["run"].get("exit_code", 1) == 0 and m["run"].get("errors", 1) == 0
print("test_install_space: %s: ATE smoothed %s m, online %s m, exit code %s" % (name, ate, ate_on, m["run"].get("exit_code")))
sys.exit(0 if ok else "%s: bad metrics %s" % (name, path))
PY
}
for launch in demo.launch euroc_nodelets.launch; do
  name=${launch%.launch}
  t1=$(date +%s)
  run roslaunch -p "$TIL_ROS_PORT" toa_imu_localization "$launch" bag:="$bag" headless:=true rate:=3 \
    output_dir:="$ws/out/$name" >"$ws/out/$name.log" 2>&1 &
  pid=$!
  wait "$pid" || true
  pid=""
  check "$name" "$ws/out/$name" "$ws/out/$name.log"
  echo "test_install_space: $name ran in $(( $(date +%s) - t1 )) s"
done
echo "test_install_space: PASS (total $(( $(date +%s) - t0 )) s, build ${t_build} s)"
