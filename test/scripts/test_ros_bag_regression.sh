#!/usr/bin/env bash
# Bag regression: the first 30 s of EuRoC V1_01 (or a synthetic flight if the data is absent) written as a bag,
# both nodes under roslaunch with rosbag play at 4x; the ROS run's smoothed ATE must be below the tolerance and
# equal to the offline runner's on the same data (same ranges, same estimator).
set -eo pipefail
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}" PYENV_VERSION=system
here=$(cd "$(dirname "$0")/../.." && pwd)
: "${TIL_BUILD_DIR:=$here/build}"
source "$TIL_BUILD_DIR/devel/setup.bash"
source "$here/scripts/lib/common.sh"
source "$here/scripts/lib/ros.sh"
bin="$TIL_BUILD_DIR/devel/lib/toa_imu_localization"
tmp=$(mktemp -d)
trap '[ -n "${TIL_KEEP_TMP:-}" ] || rm -rf "$tmp"' EXIT; echo "work dir $tmp"
data="${TIL_EUROC_DIR:-$here/data/euroc_V1_01_easy}"
tol=0.25  # m: V1_01, 5 BSs, mmMAGIC paper mode over 30 s gives ~0.1 m
if [ ! -f "$data/imu0.csv" ] && [ ! -d "$data/mav0" ]; then
  echo "EuRoC data not found at $data: using a synthetic flight"
  "$bin/make_synthetic" --out "$tmp/data" --duration 30 >/dev/null
  data="$tmp/data"
fi
# 30 s from the first ground-truth pose plus 50 ms, so that the offline run's last node (at 30 s) and last TOA epoch
# exist in the ROS run too.
"$bin/euroc_to_bag" "$data" "$tmp/test.bag" --duration 30.05
"$bin/offline_run" --data "$data" --duration 30 --scenario mmmagic_indoor_los --mode paper --num-bs 5 --seed 1 \
  --out "$tmp/offline" --quiet
til_private_master
roslaunch -p "$TIL_ROS_PORT" toa_imu_localization euroc.launch bag:="$tmp/test.bag" headless:=true rate:="${TIL_BAG_RATE:-4}" \
  play_delay_s:=1.5 output_dir:="$tmp/ros" >"$tmp/launch.log" 2>&1 || true
grep -E "^(estimator_node:|ATE)" "$tmp/launch.log" || { tail -40 "$tmp/launch.log"; exit 1; }
/usr/bin/python3 - "$tmp" "$tol" <<'PY'
import json, sys, math
tmp, tol = sys.argv[1], float(sys.argv[2])
ros = json.load(open(tmp + "/ros/metrics.json"))
off = json.load(open(tmp + "/offline/metrics.json"))
def load(p):
    d = {}
    for l in open(p):
        if l.startswith("#"): continue
        v = l.split()
        d[round(float(v[0]), 3)] = tuple(map(float, v[1:4]))
    return d
a, b = load(tmp + "/ros/smoothed_tum.txt"), load(tmp + "/offline/smoothed_tum.txt")
common = sorted(set(a) & set(b))
rms = math.sqrt(sum(sum((x - y) ** 2 for x, y in zip(a[t], b[t])) for t in common) / len(common))
print("ROS ATE smoothed %.4f m online %.4f m; offline %.4f m / %.4f m; %d common nodes, RMS position difference %.2e m"
      % (ros["ate_smoothed_m"], ros["ate_online_m"], off["ate_smoothed_m"], off["ate_online_m"], len(common), rms))
print("dropped messages: IMU %d, TOA %d" % (ros["run"]["imu_dropped"], ros["run"]["toa_dropped"]))
ok = ros["ate_smoothed_m"] < tol and abs(ros["ate_smoothed_m"] - off["ate_smoothed_m"]) < 0.005 and rms < 0.01 \
     and len(common) >= 290 and ros["run"]["imu_dropped"] == 0
# The run report holds the same evaluation record as offline_run (eval::evaluationRecord), consistent with its ATE.
ev = ros.get("evaluation") or {}
if set(ev) != set(off["evaluation"]) or not math.isclose(ev.get("ate_m", -1), ros["ate_smoothed_m"], abs_tol=1e-12):
    print("run report evaluation record differs from offline_run's: %r" % sorted(ev))
    ok = False
sys.exit(0 if ok else 1)
PY
