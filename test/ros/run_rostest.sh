#!/usr/bin/env bash
# Run one rostest (its own master on a random port) from ctest: source the devel space, run, and fail on any
# failed or missing test result.
set -eo pipefail
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}" PYENV_VERSION=system
: "${TIL_BUILD_DIR:?TIL_BUILD_DIR must point at the build folder}"
source "$TIL_BUILD_DIR/devel/setup.bash"
export ROS_LOG_DIR="$TIL_BUILD_DIR/ros_log" ROS_HOME="$TIL_BUILD_DIR/ros_home"
results=$(mktemp -d)
trap 'rm -rf "$results"' EXIT
set +e
rostest --text --results-base-dir="$results" "$1"
rc=$?
set -e
# rostest's own exit code is not enough on its own: also require a result file without failures.
xml=$(find "$results" -name '*.xml' | head -1)
[ -n "$xml" ] || { echo "run_rostest: no test result written" >&2; exit 1; }
if grep -qE '(failures|errors)="[1-9]' "$xml"; then echo "run_rostest: failures in $xml" >&2; exit 1; fi
exit $rc
