#!/usr/bin/env bash
# A real UWB flight through ROS as offline: the first 20 s of pilot0425_tdoa2_traj1 (TDOA, the downward laser) as a
# bag (scripts/util_uwb_to_bag: /imu0, /toa, /tof), played at real time into launch/util_uwb.launch with the shipped
# TDOA settings, against offline_run on the same 20 s in the node's bounded mode. Checks: every IMU, TOA and
# downward-range message received (none dropped), exit code 0, the heights used as offline, and the smoothed
# trajectory the offline one's within 5 cm RMS (z included). Without the laser input the same 20 s differ from the
# offline run by 0.24 m RMS (0.89 m at most), in height (docs/realtime.md, "The downward laser through ROS").
# SKIPs (exit 77) without the UTIL data, which is not part of the repository.
set -eo pipefail
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}" PYENV_VERSION=system
here=$(cd "$(dirname "$0")/../.." && pwd)
root=$here
source "$here/test/scripts/util_uwb_data.sh"
if [ -z "$util_dir" ]; then
  echo "test_util_uwb_ros: SKIP: no UTIL UWB data (set TIL_UTIL_UWB_DIR, or put it at ../shared/data/util_uwb)"
  exit 77
fi
: "${TIL_BUILD_DIR:=$here/build}"
source "$TIL_BUILD_DIR/devel/setup.bash"
source "$here/scripts/lib/common.sh"
source "$here/scripts/lib/ros.sh"
bin="$TIL_BUILD_DIR/devel/lib/toa_imu_localization"
flight="$util_dir/pilot0425_tdoa2_traj1"
cfg="$here/config/util_uwb_tdoa.yaml"
tmp=$(mktemp -d)
til_test_roscore "$tmp"
fail() { echo "test_util_uwb_ros: FAIL: $*"; exit 1; }

"$bin/util_uwb_to_bag" "$flight" "$tmp/flight.bag" --duration 20 --config "$cfg" >"$tmp/bag.log" 2>&1 ||
  { cat "$tmp/bag.log"; fail "util_uwb_to_bag"; }
heights=$(sed -n 's/.* \([0-9]*\) downward-range messages.*/\1/p' "$tmp/bag.log")
[ -n "$heights" ] && [ "$heights" -gt 300 ] || { cat "$tmp/bag.log"; fail "the bag has no downward ranges"; }
# The deployment: the flight's anchors (station id = anchor id + 1, as util_uwb_to_bag numbers them), no bias.
/usr/bin/python3 - "$flight/anchors.csv" "$tmp/anchors.yaml" <<'PY'
import csv, sys
with open(sys.argv[2], "w") as o:
    o.write("base_stations:\n")
    for r in csv.DictReader(open(sys.argv[1])):
        i = int(r["anchor_id"]) + 1
        o.write("  - {id: %d, position_m: [%s, %s, %s], prs_id: %d, comb_offset: 0}\n" % (i, r["x_m"], r["y_m"], r["z_m"], i))
PY
set +e
timeout 150 roslaunch toa_imu_localization util_uwb.launch bag:="$tmp/flight.bag" bs_file:="$tmp/anchors.yaml" \
  config:="$cfg" rate:=1 play_delay_s:=1.5 output_dir:="$tmp/ros" >"$tmp/ros.log" 2>&1
set -e
[ -f "$tmp/ros/metrics.json" ] || { tail -30 "$tmp/ros.log"; fail "the node wrote no metrics.json"; }
node=$(PYTHONPATH="$here/python" /usr/bin/python3 -m til_experiment.common)  # e.g. --set smoother_window_s=5.0 ...
"$bin/offline_run" --data "$flight" --config "$cfg" --duration 20 $node \
  --out "$tmp/offline" --quiet 2>"$tmp/offline.log" || { cat "$tmp/offline.log"; fail "offline_run"; }

PYTHONPATH="$here/python" /usr/bin/python3 - "$tmp" "$heights" <<'PY'
import json, math, sys
from til_experiment.common import read_tum_positions as tum
tmp, heights = sys.argv[1], int(sys.argv[2])
m = json.load(open(f"{tmp}/ros/metrics.json"))
o = json.load(open(f"{tmp}/offline/metrics.json"))
run = m["run"]
# The bag's stamps are the log's + 1 s (util_uwb_to_bag).
ros = {round(t - 1.0, 3): p for t, p in tum(f"{tmp}/ros/smoothed_tum.txt").items()}
off = tum(f"{tmp}/offline/smoothed_tum.txt")
common = sorted(set(ros) & set(off))
d2 = [sum((a - b) ** 2 for a, b in zip(ros[t], off[t])) for t in common]
rms = math.sqrt(sum(d2) / max(1, len(d2)))
z = math.sqrt(sum((ros[t][2] - off[t][2]) ** 2 for t in common) / max(1, len(common)))
used_ros, used_off = m["diagnostics"].get("heights_used", 0), o["diagnostics"].get("heights_used", 0)
print("ROS: exit code %d, IMU / TOA / downward-range messages %d / %d / %d (dropped %d / %d / %d), queue dropped %d, "
      "heights used %d (offline %d); %d of %d / %d poses in common, RMS difference %.4f m (z %.4f m); callbacks at "
      "the real-time priority %d: %.3f of them"
      % (run["exit_code"], run["imu_messages"], run["toa_messages"], run["height_messages"], run["imu_dropped"],
         run["toa_dropped"], run["height_dropped"], run["worker_queue_dropped"], used_ros, used_off, len(common),
         len(ros), len(off), rms, z, run.get("callback_realtime_priority", 0), run.get("callback_realtime_fraction", 0.0)))
ok = run["exit_code"] == 0
ok &= run["height_messages"] == heights and run["height_dropped"] == 0 and run["imu_dropped"] == 0
ok &= run["toa_dropped"] == 0 and run["worker_queue_dropped"] == 0
# A height that reaches the node after its node was updated is attached with the next update, as offline (a late
# measurement), so every one offline uses is used; one at or before the estimator's start is not (there are none
# at 1x: measured equal). 1 % of slack for that.
ok &= used_off > 300 and abs(used_ros - used_off) <= 0.01 * used_off
# The same 20 s: the poses from the initialisation on, at the same stamps.
ok &= len(common) >= 0.98 * len(off) and len(off) > 800
# Measured on the whole flight at real time: 1.8 mm RMS (18 mm at most; the node's messages cross topics in their
# own order, where offline feeds them by stamp); on these 20 s 1.6 mm. 5 cm leaves room for a loaded machine;
# without the laser input these 20 s differ by 0.24 m RMS.
ok &= rms < 0.05 and z < 0.05
sys.exit(0 if ok else 1)
PY
echo "test_util_uwb_ros: PASS"
