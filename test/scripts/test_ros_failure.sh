#!/usr/bin/env bash
# A failure mid-flight loses nothing and is never reported as success: estimator_node on a short synthetic bag with a
# failure injected at one epoch (the test-only parameter test_fail_at_epoch throws inside the estimator's update).
#  1. default max_recoveries: the estimator restarts from its last good state and the run goes on to the end;
#     metrics.json counts 1 error, the trajectory covers the whole flight, the node's exit code (run.exit_code) is 1.
#  2. max_recoveries 0: the node cannot go on; it writes what it computed up to the failure and exits with 1 at once.
# Both runs must equal offline_run on the same flight with the same failure (to 1e-6 m): the state the estimator
# restarts from and what follows depend on the input alone, not on the machine's load or the playback's timing.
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
# The same failures offline (the node's graph settings, as test_ros_bag_regression): exit code 1, outputs written.
node=$(PYTHONPATH="$here/python" /usr/bin/python3 -m til_experiment.common)  # e.g. --set smoother_window_s=5.0 ...
for r in "recovered 10" "stopped 0"; do
  set -- $r
  set +e
  "$bin/offline_run" --data "$tmp/data" --scenario mmmagic_indoor_los --mode paper --num-bs 5 --seed 1 \
    $node --set test_fail_at_epoch=40 --set max_recoveries="$2" --out "$tmp/offline_$1" \
    --quiet 2>"$tmp/offline_$1.log"
  rc=$?
  set -e
  [ $rc -eq 1 ] || { cat "$tmp/offline_$1.log"; fail "offline $1: exit code $rc, not 1"; }
done
PYTHONPATH="$here/python" /usr/bin/python3 - "$tmp" <<'PY'
import json, math, sys
from til_experiment.common import read_tum_positions as tum
tmp = sys.argv[1]
def load(name):
    m = json.load(open(f"{tmp}/{name}/metrics.json"))
    return m["run"], tum(f"{tmp}/{name}/smoothed_tum.txt"), m.get("ate_smoothed_m", float("nan"))
def rms(a, b):  # over the common stamps; also whether the stamps are the same
    c = sorted(set(a) & set(b))
    r = math.sqrt(sum(sum((x - y) ** 2 for x, y in zip(a[t], b[t])) for t in c) / max(1, len(c)))
    return r, len(c) == len(a) == len(b)
ok = True
for name, n_range in (("recovered", (110, 125)), ("stopped", (35, 41))):
    r, s, ate = load(name)
    o, so, ate_o = load("offline_" + name)
    d, same_stamps = rms(s, so)
    print("%s: errors %d, failed %d, exit_code %d, %d smoothed poses, ATE %.3f m; IMU / TOA dropped %d / %d, "
          "ranges late %d; offline: errors %d, failed %d, %d poses, ATE %.3f m; RMS difference %.2e m"
          % (name, r["errors"], r["failed"], r["exit_code"], len(s), ate, r["imu_dropped"], r["toa_dropped"],
             r["ranges_late"], o["errors"], o["failed"], len(so), ate_o, d))
    # recovered: 12 s at 10 Hz is ~120 nodes, the restarted estimator carries on to the end; stopped: what was
    # computed before the failure (epochs 0..39) is written, nothing after it.
    ok &= r["errors"] == 1 and r["exit_code"] == 1 and n_range[0] <= len(s) <= n_range[1]
    ok &= r["failed"] == (name == "stopped") and o["errors"] == 1 and o["failed"] == r["failed"]
    # No input lost or late on the way (that would be another test's failure, named here); then the same input
    # gives the same arithmetic: 1e-6 m covers the TUM files' printed digits and the bag's Vicon round trip.
    if r["imu_dropped"] or r["toa_dropped"] or r["ranges_late"]:
        print("  the ROS run lost or delayed input: it cannot equal the offline run")
        ok = False
    ok &= same_stamps and d < 1e-6
sys.exit(0 if ok else 1)
PY
echo "failures: counted, outputs written, non-zero exit"
