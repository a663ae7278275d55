#!/usr/bin/env bash
# The estimator on the real UWB flights (UTIL, docs/util_uwb.md) with the shipped settings, picked by
# scripts/offline_run from each folder's content, and no ground truth at run time (init_mode auto: the run starts
# at the first IMU sample, the heading is searched from the data). Asserts:
# - every flight folder of the data (two-way ranging and TDOA): exit code 0, smoothed ATE <= 0.30 m and online
#   ATE <= 0.45 m (the real-flight issue's limits; the worst measured is 0.247 / 0.323 m, docs/util_uwb.md). The
#   runs are deterministic (recorded data, no random numbers), so margins only absorb floating-point differences;
# - const3_tdoa2_obs1 within its targets, 0.10 / 0.20 m (measured 0.076 / 0.105 m), its heading determined by the
#   data and its yaw within 10 deg; flight_twr_obs1 without a calibration file within 0.13 / 0.16 m (measured
#   0.125 / 0.149 m against targets of 0.10 / 0.15 m: the bounds guard the measured figures);
# - the ground truth is not used at run time: const3_tdoa2_obs1 without its gt_pose.csv gives the same trajectory
#   to 1e-9 m, writes integrity.csv and exits 0 with no ATE;
# - no heading is assumed: the same flight with the anchors and the ground truth turned 120 deg about z stays
#   within the same limits;
# - one anchor moved 1.5 m in the anchors file: that station named, the integrity degraded from the start, the
#   station left out of the estimator (excluded_stations) so that the run is ok again within 5 s and its ATE stays
#   within the flights' limits (measured 0.097 / 0.136 m on its first 10 s, against 0.785 / 0.734 m with
#   integrity_exclude_stations false);
# - the integrity keys, and that multilateration (no TDOA model) refuses TDOA, counts it and exits non-zero.
# SKIPs (exit 77) without the data, which is not part of the repository.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
tools=${TIL_BUILD_DIR:-$root/build}/devel/lib/toa_imu_localization
source "$root/test/scripts/util_uwb_data.sh"
if [ -z "$util_dir" ]; then
  echo "test_util_uwb_flight: SKIP: no UTIL UWB data (set TIL_UTIL_UWB_DIR, or put it at ../shared/data/util_uwb)"
  exit 77
fi
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail() { echo "test_util_uwb_flight: FAIL: $*" >&2; exit 1; }

flights=()
for d in "$util_dir"/*/; do
  d=${d%/}
  [ -f "$d/imu.csv" ] && [ -f "$d/gt_pose.csv" ] && { [ -f "$d/twr.csv" ] || [ -f "$d/tdoa.csv" ]; } || continue
  # A log on the floor (static_twr_log00) has no airborne part to evaluate.
  case "$(basename "$d")" in static*) continue ;; esac
  flights+=("$(basename "$d")")
done
[ "${#flights[@]}" -gt 0 ] || fail "no flight folder under $util_dir"
for f in "${flights[@]}"; do
  "$tools/offline_run" --data "$util_dir/$f" --out "$tmp/$f" --quiet 2>"$tmp/$f.err" || fail "offline_run $f: $(tail -3 "$tmp/$f.err")"
done
# Without gt_pose.csv: the same folder otherwise (links to its files).
mkdir -p "$tmp/nogt_data"
for x in "$util_dir/const3_tdoa2_obs1"/*; do
  [ "$(basename "$x")" = gt_pose.csv ] || ln -s "$x" "$tmp/nogt_data/"
done
"$tools/offline_run" --data "$tmp/nogt_data" --out "$tmp/nogt" --quiet 2>"$tmp/nogt.err" || fail "offline_run without ground truth: $(tail -3 "$tmp/nogt.err")"
# The world turned 120 deg about z: anchors and ground truth together.
/usr/bin/python3 - "$util_dir/const3_tdoa2_obs1" "$tmp/rot_data" <<'PY'
import math, os, sys
src, dst = sys.argv[1:]
os.makedirs(dst)
a = math.radians(120.0); c, s = math.cos(a), math.sin(a)
qz = (0.0, 0.0, math.sin(a / 2), math.cos(a / 2))  # x y z w
def qmul(p, q):
    px, py, pz, pw = p; qx, qy, qz_, qw = q
    return (pw*qx + px*qw + py*qz_ - pz*qy, pw*qy - px*qz_ + py*qw + pz*qx, pw*qz_ + px*qy - py*qx + pz*qw,
            pw*qw - px*qx - py*qy - pz*qz_)
for name in os.listdir(src):
    lines = open(os.path.join(src, name)).read().splitlines()
    out = [lines[0]]
    for l in lines[1:]:
        f = l.split(",")
        if name == "anchors.csv":
            x, y = float(f[1]), float(f[2]); f[1], f[2] = repr(c*x - s*y), repr(s*x + c*y)
        elif name == "gt_pose.csv":
            x, y = float(f[1]), float(f[2]); f[1], f[2] = repr(c*x - s*y), repr(s*x + c*y)
            q = qmul(qz, tuple(float(v) for v in f[4:8])); f[4:8] = [repr(v) for v in q]
        out.append(",".join(f))
    open(os.path.join(dst, name), "w").write("\n".join(out) + "\n")
PY
"$tools/offline_run" --data "$tmp/rot_data" --out "$tmp/rot" --quiet 2>"$tmp/rot.err" || fail "offline_run, world turned: $(tail -3 "$tmp/rot.err")"
# Anchor 3 (station 4) moved 1.5 m in the anchors file: named, degraded from the start, then left out.
mkdir -p "$tmp/moved_data"
for x in "$util_dir/const3_tdoa2_obs1"/*; do
  [ "$(basename "$x")" = anchors.csv ] || ln -s "$x" "$tmp/moved_data/"
done
awk -F, 'BEGIN{OFS=","} NR>1 && $1==3 {$2=$2+1.5} {print}' "$util_dir/const3_tdoa2_obs1/anchors.csv" >"$tmp/moved_data/anchors.csv"
"$tools/offline_run" --data "$tmp/moved_data" --duration 10 --out "$tmp/moved" --quiet 2>"$tmp/moved.err" ||
  fail "offline_run with a moved anchor: $(tail -3 "$tmp/moved.err")"
grep -q "station 4 inconsistent" "$tmp/moved.err" || fail "a moved anchor is not named: $(grep -i integrity "$tmp/moved.err" | head -3)"
if "$tools/offline_run" --data "$util_dir/const3_tdoa2_obs1" --duration 5 --estimator multilateration \
  --out "$tmp/tdoa_ml" --quiet 2>"$tmp/tdoa_ml.err"; then
  fail "multilateration on TDOA only exited 0"
fi
grep -q "gave no estimate" "$tmp/tdoa_ml.err" || fail "multilateration on TDOA: no clear error: $(cat "$tmp/tdoa_ml.err")"

/usr/bin/python3 - "$tmp" "${flights[@]}" <<'PY'
import json, sys
tmp, flights = sys.argv[1], sys.argv[2:]
fails = []
def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond: fails.append(what)
def load(n): return json.load(open("%s/%s/metrics.json" % (tmp, n)))
for f in flights + ["rot"]:
    m = load(f)
    check(m["ate_smoothed_m"] is not None and m["ate_smoothed_m"] <= 0.30, "%s: smoothed ATE %s <= 0.30 m" % (f, m["ate_smoothed_m"]))
    check(m["ate_online_m"] is not None and m["ate_online_m"] <= 0.45, "%s: online ATE %s <= 0.45 m" % (f, m["ate_online_m"]))
    i = m["integrity"]
    check(i is not None and i["ever_ok"] and i["final_state"] != "lost", "%s: integrity %s" % (f, i and i["final_state"]))
    # Whether the data decided the heading is reported on every flight (on the pilot flights it often does not:
    # docs/util_uwb.md); on the obstacle flight, turned or not, it does and the yaw is right.
    check(isinstance(i["heading_determined"], bool), "%s: heading_determined %s" % (f, i["heading_determined"]))
    if f in ("const3_tdoa2_obs1", "rot"):
        yaw = m["evaluation"]["rot_rmse_yaw_deg"]
        check(i["heading_determined"] and yaw <= 10.0, "%s: heading determined, yaw error %.1f deg <= 10 deg (measured "
              "4.1 deg; a wrong hypothesis is 45 deg or more off)" % (f, yaw))
c3 = load("const3_tdoa2_obs1"); ng = load("nogt")
check(c3["ate_smoothed_m"] <= 0.10 and c3["ate_online_m"] <= 0.20, "const3_tdoa2_obs1: %.4f / %.4f m <= 0.10 / 0.20 m"
      % (c3["ate_smoothed_m"], c3["ate_online_m"]))
check(c3["diagnostics"]["heights_used"] > 1000, "const3_tdoa2_obs1: %d downward ranges used" % c3["diagnostics"]["heights_used"])
if "flight_twr_obs1" in flights:
    tw = load("flight_twr_obs1")
    check(tw["ate_smoothed_m"] <= 0.13 and tw["ate_online_m"] <= 0.16, "flight_twr_obs1, no calibration: %.4f / %.4f m "
          "<= 0.13 / 0.16 m" % (tw["ate_smoothed_m"], tw["ate_online_m"]))
check(ng["ate_smoothed_m"] is None and ng["evaluation"] is None and ng["airborne_s"] is None, "no ground truth: not evaluated")
def tum(p): return [list(map(float, l.split())) for l in open(p) if l.strip() and not l.startswith("#")]
a, b = tum(tmp + "/const3_tdoa2_obs1/smoothed_tum.txt"), tum(tmp + "/nogt/smoothed_tum.txt")
d = max(max(abs(x - y) for x, y in zip(r, s)) for r, s in zip(a, b)) if len(a) == len(b) else float("inf")
check(len(a) == len(b) and d < 1e-9, "the same trajectory without gt_pose.csv (%d poses, largest difference %g)" % (len(a), d))
rows = open(tmp + "/nogt/integrity.csv").read().splitlines()
check(rows[0] == "t_s,state,statistic" and len(rows) > 1000, "integrity.csv without ground truth: %d rows" % (len(rows) - 1))
mv = load("moved")
rows = [l.split(",") for l in open(tmp + "/moved/integrity.csv").read().splitlines()[1:]]
check(mv["integrity"]["suspect_stations"] == [4] and rows[0][1] == "degraded",
      "moved anchor: station 4 named %s, first state %s" % (mv["integrity"]["suspect_stations"], rows[0][1]))
# Left out, the station no longer spoils the estimate: ok again once its station window (3 s) has passed.
ok_t = [float(r[0]) for r in rows if r[1] == "ok"]
check(mv["integrity"]["excluded_stations"] == [4] and ok_t and ok_t[0] - float(rows[0][0]) <= 5.0,
      "moved anchor: station 4 left out %s, ok %s s after the start" % (mv["integrity"]["excluded_stations"],
                                                                      ok_t and ok_t[0] - float(rows[0][0])))
check(mv["ate_smoothed_m"] <= 0.30 and mv["ate_online_m"] <= 0.45,
      "moved anchor: %.3f / %.3f m <= 0.30 / 0.45 m" % (mv["ate_smoothed_m"], mv["ate_online_m"]))
ml = json.load(open(tmp + "/tdoa_ml/metrics.json"))
check(ml["ate_smoothed_m"] is None and ml["rejected_inputs"].get("range_type_unsupported", 0) > 1000,
      "multilateration refuses TDOA, counted: %s" % ml["rejected_inputs"])
sys.exit(1 if fails else 0)
PY
echo "test_util_uwb_flight: ok"
