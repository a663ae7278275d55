#!/usr/bin/env bash
# Bad configuration and bad paths: both nodes refuse to start with the list of every bad parameter (wrong type,
# bad value, unknown key); the converter names a missing folder; scripts/demo names a missing bag.
set -eo pipefail
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}" PYENV_VERSION=system
here=$(cd "$(dirname "$0")/../.." && pwd)
: "${TIL_BUILD_DIR:=$here/build}"
source "$TIL_BUILD_DIR/devel/setup.bash"
source "$here/scripts/lib/common.sh"
source "$here/scripts/lib/ros.sh"
bin="$TIL_BUILD_DIR/devel/lib/toa_imu_localization"
tmp=$(mktemp -d)
til_test_roscore "$tmp"
fail() { echo "FAIL: $*"; exit 1; }
expect_in() { grep -qF -- "$1" "$2" || { cat "$2"; fail "expected '$1'"; }; }

rosparam set /estimator_node/node_rate_hz '"ten"'
rosparam set /estimator_node/imu_queue_size 1.5
rosparam set /estimator_node/num_bs 9
rosparam set /estimator_node/init_mod ground_truth
set +e; timeout 20 "$bin/estimator_node" >"$tmp/est.log" 2>&1; rc=$?; set -e
[ "$rc" = 1 ] || { cat "$tmp/est.log"; fail "estimator_node exit code $rc, expected 1"; }
expect_in "node_rate_hz: expected a number, got a string" "$tmp/est.log"
expect_in "imu_queue_size: expected an integer, got a double" "$tmp/est.log"
expect_in "num_bs: 9 is not in 1..5" "$tmp/est.log"
expect_in "init_mod: unknown parameter" "$tmp/est.log"

rosparam set /toa_generator_node/mode bogus
rosparam set /toa_generator_node/scenario nowhere
rosparam set /toa_generator_node/seed '"x"'
set +e; timeout 20 "$bin/toa_generator_node" >"$tmp/gen.log" 2>&1; rc=$?; set -e
[ "$rc" = 1 ] || { cat "$tmp/gen.log"; fail "toa_generator_node exit code $rc, expected 1"; }
expect_in "mode:" "$tmp/gen.log"
expect_in "scenario:" "$tmp/gen.log"
expect_in "seed: expected an integer" "$tmp/gen.log"
# A deployment file with a bad entry: the node names the parameter, the file, the line and the entry.
printf 'base_stations:\n  - {id: 1, position_m: [0, 0], prs_id: 1, comb_offset: 0}\n' >"$tmp/bs.yaml"
rosparam set /toa_generator_node/bs_file "$tmp/bs.yaml"
set +e; timeout 20 "$bin/toa_generator_node" >"$tmp/gen.log" 2>&1; rc=$?; set -e
[ "$rc" = 1 ] || { cat "$tmp/gen.log"; fail "toa_generator_node with a bad bs_file: exit code $rc, expected 1"; }
expect_in "bs_file: invalid deployment file $tmp/bs.yaml" "$tmp/gen.log"
expect_in "$tmp/bs.yaml:2: base station #1 (id 1): key 'position_m': must have 3 numbers" "$tmp/gen.log"

set +e; "$bin/euroc_to_bag" "$tmp/missing" "$tmp/x.bag" >"$tmp/conv.log" 2>&1; rc=$?; set -e
[ "$rc" = 1 ] || fail "euroc_to_bag on a missing folder: exit code $rc"
expect_in "missing" "$tmp/conv.log"
set +e; "$here/scripts/demo" --headless --bag "$tmp/nothing.bag" >"$tmp/demo.log" 2>&1; rc=$?; set -e
[ "$rc" = 2 ] || { cat "$tmp/demo.log"; fail "scripts/demo with a missing bag: exit code $rc"; }
expect_in "does not exist" "$tmp/demo.log"
echo "bad input: every problem listed"
