#!/usr/bin/env bash
# A failure mid-flight loses nothing and is never reported as success: estimator_node on a short synthetic bag with a
# failure injected at one epoch (the test-only parameter test_fail_at_epoch throws inside the estimator's update).
#  1. default max_recoveries: the estimator restarts from its last good state and the run goes on to the end;
#     metrics.json counts 1 error, the trajectory covers the whole flight, the node's exit code (run.exit_code) is 1.
#  2. max_recoveries 0: the node cannot go on; it writes what it computed up to the failure and exits with 1 at once.
set -eo pipefail
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}" PYENV_VERSION=system
here=$(cd "$(dirname "$0")/../.." && pwd)
: "${TIL_BUILD_DIR:=$here/build}"
source "$TIL_BUILD_DIR/devel/setup.bash"
source "$here/scripts/lib/common.sh"
source "$here/scripts/lib/ros.sh"
bin="$TIL_BUILD_DIR/devel/lib/toa_imu_localization"
tmp=$(mktemp -d)
til_private_master
roscore -p "$TIL_ROS_PORT" >"$tmp/roscore.log" 2>&1 &
core=$!
trap 'kill -INT $core 2>/dev/null; wait $core 2>/dev/null; [ -n "${TIL_KEEP_TMP:-}" ] || rm -rf "$tmp"' EXIT
for i in $(seq 50); do rosparam list >/dev/null 2>&1 && break; sleep 0.2; done
fail() { echo "FAIL: $*"; exit 1; }
"$bin/make_synthetic" --out "$tmp/data" --duration 12 >/dev/null
"$bin/euroc_to_bag" "$tmp/data" "$tmp/test.bag" >/dev/null

# The parameters are set on the master before roslaunch: config/estimator.yaml leaves both keys commented out, so
# its rosparam load does not override them.
run() {  # run NAME MAX_RECOVERIES: the headless launch on the running master with the failure at epoch 40 (4 s)
  rosparam delete /estimator_node >/dev/null 2>&1 || true
  rosparam set /estimator_node/test_fail_at_epoch 40
  rosparam set /estimator_node/max_recoveries "$2"
  set +e
  timeout 120 roslaunch toa_imu_localization euroc.launch bag:="$tmp/test.bag" headless:=true rate:=2 \
    play_delay_s:=1.0 output_dir:="$tmp/$1" >"$tmp/$1.log" 2>&1
  set -e
  grep -q "exiting with code 1" "$tmp/$1.log" || { tail -30 "$tmp/$1.log"; fail "$1: the node did not exit with code 1"; }
  [ -f "$tmp/$1/metrics.json" ] || { tail -30 "$tmp/$1.log"; fail "$1: no metrics.json"; }
}
run recovered 10
run stopped 0
/usr/bin/python3 - "$tmp" <<'PY'
import json, sys
tmp = sys.argv[1]
def load(name):
    m = json.load(open(f"{tmp}/{name}/metrics.json"))
    n = sum(1 for l in open(f"{tmp}/{name}/smoothed_tum.txt") if not l.startswith("#"))
    return m["run"], n, m.get("ate_smoothed_m", float("nan"))
ok = True
r, n, ate = load("recovered")
print("recovered: errors %d, failed %d, exit_code %d, %d smoothed poses, ATE %.3f m" % (r["errors"], r["failed"], r["exit_code"], n, ate))
# 12 s at 10 Hz is ~120 nodes; the restarted estimator carries on to the end. The restart starts from the last good
# state carried forward 0.1 s, so the run stays far from a divergence (metres): ATE below 0.5 m (measured 0.17 m).
ok &= r["errors"] == 1 and r["failed"] == 0 and r["exit_code"] == 1 and n >= 110 and ate < 0.5
r, n, ate = load("stopped")
print("stopped: errors %d, failed %d, exit_code %d, %d smoothed poses" % (r["errors"], r["failed"], r["exit_code"], n))
# What was computed before the failure (epochs 0..39) is written; nothing after it.
ok &= r["errors"] == 1 and r["failed"] == 1 and r["exit_code"] == 1 and 35 <= n <= 41
sys.exit(0 if ok else 1)
PY
echo "failures: counted, outputs written, non-zero exit"
