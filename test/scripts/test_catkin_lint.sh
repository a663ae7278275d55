#!/usr/bin/env bash
# catkin_lint on the package (CMakeLists.txt and package.xml): fails on any error and on any warning other than
# the two below, which are by design:
#   uninstalled_script: scripts/* and tools/*.py are source-tree commands (they build on demand, read the source
#                       tree and .venv); the install space gets the nodes, nodelets and launch files instead
#                       (CMakeLists.txt, "Install space").
#   env_var:            TIL_EUROC_DIR in the environment points the tests at another copy of the EuRoC files.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
command -v catkin_lint >/dev/null || { echo "test_catkin_lint: catkin_lint missing (scripts/install_deps installs catkin-lint)" >&2; exit 1; }
out=$(mktemp)
trap 'rm -f "$out"' EXIT
skip=()
for d in "$root"/build* "$root/.venv" "$root/results"; do skip+=(--skip-path "$d"); done
set +e
catkin_lint -W1 --strict --ignore uninstalled_script --ignore env_var "${skip[@]}" "$root" >"$out" 2>&1
rc=$?
set -e
cat "$out"
# It must have checked this package and nothing else (a wrong path would check nothing and pass).
grep -q "checked 1 packages" "$out" || { echo "test_catkin_lint: FAIL: toa_imu_localization was not checked" >&2; exit 1; }
if [ $rc -ne 0 ] || grep -qE ": (error|warning):" "$out"; then
  echo "test_catkin_lint: FAIL: catkin_lint reports problems (exit code $rc)" >&2
  exit 1
fi
echo "test_catkin_lint: PASS (no error, no warning besides the two justified above)"
