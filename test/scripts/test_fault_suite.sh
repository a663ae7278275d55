#!/usr/bin/env bash
# scripts/fault_suite --quick (30 s of V1_01, offline and through the ROS nodes): every row is there with its
# trajectories written and no crash, the faults did what they say, and the clean row is a plain offline_run.
set -eo pipefail
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}" PYENV_VERSION=system ROSCONSOLE_STDOUT_LINE_BUFFERED=1
here=$(cd "$(dirname "$0")/../.." && pwd)
: "${TIL_BUILD_DIR:=$here/build}"
export TIL_BUILD_DIR
source "$TIL_BUILD_DIR/devel/setup.bash"
export ROS_LOG_DIR="${ROS_LOG_DIR:-$TIL_BUILD_DIR/ros_log}"
bin="$TIL_BUILD_DIR/devel/lib/toa_imu_localization"
data="${TIL_EUROC_DIR:-$here/data/euroc_V1_01_easy}"
[ -f "$data/imu0.csv" ] || [ -d "$data/mav0" ] || { echo "EuRoC data not found at $data: skipped"; exit 77; }
tmp=$(mktemp -d)
trap '[ -n "${TIL_KEEP_TMP:-}" ] || rm -rf "$tmp"' EXIT; echo "work dir $tmp"
# A bad spec is an error naming the item.
if "$bin/offline_run" --data "$data" --out "$tmp/bad" --fault "outliers=0.2:2,imu_gap=1:1" 2>"$tmp/bad.err"; then
  echo "a bad --fault spec was accepted"; exit 1
fi
grep -q "fault spec item 'outliers=0.2:2'" "$tmp/bad.err" || { cat "$tmp/bad.err"; exit 1; }
# The suite's offline rows run the graph as the ROS nodes do (config/estimator.yaml's bounded window, refine_history).
node=$(PYTHONPATH="$here/python" /usr/bin/python3 -m til_experiment.common)  # e.g. --set smoother_window_s=5.0 ...
"$bin/offline_run" --data "$data" --duration 30 --scenario mmmagic_indoor_los --mode paper --num-bs 5 --seed 1 \
  $node --out "$tmp/plain" --quiet
start=$(date +%s)
PYTHONPATH="$here/python" /usr/bin/python3 -m til_experiment faults --quick --data "$data" --out "$tmp/suite"
echo "fault_suite --quick took $(( $(date +%s) - start )) s"
/usr/bin/python3 - "$tmp" <<'PY'
import json, math, os, sys
tmp = sys.argv[1]
doc = json.load(open(tmp + "/suite/fault_suite.json"))
rows = {r["name"]: r for r in doc["rows"]}
expected = ["clean", "outliers 20% +2..20 m", "IMU gap 1 s @15 s", "ground-truth gap 5 s @15 s", "ROS clean 10x",
            "ROS outliers 20% +2..20 m", "ROS IMU gap 1 s @15 s", "ROS bag played twice 10x"]
bad = []
def check(ok, what):
    if not ok: bad.append(what)
check(sorted(rows) == sorted(expected), "rows %s, expected %s" % (sorted(rows), sorted(expected)))
check(os.path.getsize(tmp + "/suite/fault_suite.md") > 0, "fault_suite.md is empty")
for name, r in rows.items():
    check(all(r["outputs"].values()), "%s: outputs missing %r" % (name, r["outputs"]))
    # A run that lost input (dropped messages, e.g. on a loaded machine, ranges that came after their node had left
    # the smoother's window, or those of a start refused for a TOA too far behind the IMU) says so by its exit code.
    lost = (r.get("ranges_too_late") or 0) + (r.get("ranges_lost_at_start") or 0)
    want = 1 if (r.get("dropped") or 0) > 0 or lost > 0 else 0
    check(r["exit_code"] == want, "%s: exit code %r with %r dropped messages, %r ranges too late, %r lost at the start" % (
          name, r["exit_code"], r.get("dropped"), r.get("ranges_too_late"), r.get("ranges_lost_at_start")))
    check(r["errors"] == 0, "%s: %r estimator errors" % (name, r["errors"]))
    check(r["ate_smoothed_m"] is not None and math.isfinite(r["ate_smoothed_m"]), "%s: ATE %r" % (name, r["ate_smoothed_m"]))
    if r["path"] == "ros":
        check(r["roslaunch_rc"] == 0, "%s: roslaunch exit code %r" % (name, r["roslaunch_rc"]))
plain = json.load(open(tmp + "/plain/metrics.json"))
c = rows.get("clean", {})
# The clean row is offline_run without --fault; its ATE is re-evaluated by scripts/evaluate from the TUM file
# (9 decimals), so it equals the run's own ATE to well below 1e-6 m.
check(abs((c.get("ate_smoothed_m") or 0) - plain["ate_smoothed_m"]) < 1e-6, "clean %r != plain offline_run %r" % (
      c.get("ate_smoothed_m"), plain["ate_smoothed_m"]))
check(abs((c.get("ate_online_m") or 0) - plain["ate_online_m"]) < 1e-6, "clean online ATE != plain offline_run's")
o = rows.get("outliers 20% +2..20 m", {})
f = o.get("faults") or {}
# 30 s at 5 Hz x 5 BSs = 750 ranges, 20 % outliers among the detected ones: 150 +- 11 (binomial); > 100 is safe.
check(f.get("ranges_outlier", 0) > 100, "outlier row: %r outliers injected" % f.get("ranges_outlier"))
g = rows.get("IMU gap 1 s @15 s", {})
# 1 s of a 200 Hz IMU: 200 samples (+-1 for the stamps at the window's edges).
check(199 <= ((g.get("faults") or {}).get("imu_removed") or 0) <= 201, "IMU gap row removed %r" % g.get("faults"))
check("recovery_s" in g, "IMU gap row has no recovery time")
h = rows.get("ground-truth gap 5 s @15 s", {})
# 5 s without ground truth at 5 Hz: 25 epochs without ranges.
check(h.get("ranges_skipped_gt_gap") == 25, "ground-truth gap row: %r epochs skipped" % h.get("ranges_skipped_gt_gap"))
rc = rows.get("ROS clean 10x", {})
# V1_01, 5 BSs, mmMAGIC paper mode over 30 s gives ~0.1 m (test_ros_bag_regression's tolerance).
check((rc.get("ate_smoothed_m") or 1e9) < 0.25, "ROS clean ATE %r" % rc.get("ate_smoothed_m"))
# The ROS path gets the same faults: the generator node's faults parameter draws the offline outliers, the bag from
# euroc_to_bag --fault holds the offline IMU gap. A ROS row that dropped nothing and got every TOA within toa_wait_s
# is fed the offline stream, so its ATE equals the offline row's (1e-6 m: the TUM files' 9 decimals); with drops or
# late ranges (a loaded machine) the comparison is reported and skipped.
for ros_name, off_name in (("ROS outliers 20% +2..20 m", "outliers 20% +2..20 m"), ("ROS IMU gap 1 s @15 s", "IMU gap 1 s @15 s"),
                           ("ROS clean 10x", "clean")):
    r, o = rows.get(ros_name, {}), rows.get(off_name, {})
    if r.get("dropped") == 0 and r.get("ranges_late") == 0:
        for k in ("ate_smoothed_m", "ate_online_m"):
            check(abs((r.get(k) or 0) - (o.get(k) or 1e9)) < 1e-6, "%s %s %r != offline %r" % (ros_name, k, r.get(k), o.get(k)))
    else:
        print("%s: %r dropped, %r late ranges: not compared with the offline row" % (ros_name, r.get("dropped"), r.get("ranges_late")))
# The bag played twice: the second play restarts the run (time-jump reset), and its IMU-rate odometry is that of
# the second play only, evaluated like its trajectories (a record holding both plays went back in time and had
# no ATE). Within 1.5x of the clean ROS row's odometry ATE: the same 30 s of flight, the same estimator.
tw = rows.get("ROS bag played twice 10x", {})
check(tw.get("ate_odometry_m") is not None and rc.get("ate_odometry_m") is not None
      and tw["ate_odometry_m"] <= 1.5 * rc["ate_odometry_m"],
      "twice-played odometry ATE %r against the clean row's %r" % (tw.get("ate_odometry_m"), rc.get("ate_odometry_m")))
for b in bad: print("FAIL:", b)
print("fault suite quick: %d rows, %d problems" % (len(rows), len(bad)))
sys.exit(1 if bad else 0)
PY
