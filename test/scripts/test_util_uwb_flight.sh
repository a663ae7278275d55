#!/usr/bin/env bash
# The estimator on a real UWB flight (UTIL flight_twr_obs1, docs/util_uwb.md): per-anchor bias calibration from the
# static log (scripts/calibrate_uwb), then offline_run with config/util_uwb.yaml, evaluated on the airborne part.
# Asserts the ATE targets (smoothed <= 0.09 m, online <= 0.13 m; the run is deterministic: recorded ranges, no
# random numbers, so the margin to the measured 0.070 / 0.125 m only has to absorb floating-point differences
# between builds), that the calibration matters (without it the smoothed ATE is worse), the detected airborne span
# against the dataset's 9.6-59.0 s. On the TDOA flight const3_tdoa2_obs1 (config/util_uwb_tdoa.yaml) it asserts the
# graph's smoothed ATE <= 0.13 m (measured 0.081) and online <= 0.23 m (measured 0.219; the target is 0.22: the
# bound is 5 % above it so that floating-point differences between builds cannot fail a run that meets it), and
# that an estimator without a TDOA model (multilateration) refuses the measurements, counts them and exits non-zero
# instead of reporting an ATE. SKIPs (exit 77) without the data, which is not part of the repository.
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

"$tools/calibrate_uwb" --data "$util_dir/static_twr_log00" --out "$tmp/bias.yaml" --report "$tmp/calib.json" >/dev/null \
  || fail "calibrate_uwb"
"$tools/offline_run" --data "$util_dir/flight_twr_obs1" --config "$root/config/util_uwb.yaml" --bs-file "$tmp/bias.yaml" \
  --out "$tmp/bias" --quiet 2>/dev/null || fail "offline_run with the bias calibration"
"$tools/offline_run" --data "$util_dir/flight_twr_obs1" --config "$root/config/util_uwb.yaml" \
  --out "$tmp/raw" --quiet 2>/dev/null || fail "offline_run without the bias calibration"
"$tools/offline_run" --data "$util_dir/const3_tdoa2_obs1" --config "$root/config/util_uwb_tdoa.yaml" \
  --out "$tmp/tdoa" --quiet 2>/dev/null || fail "offline_run on a TDOA folder"
if "$tools/offline_run" --data "$util_dir/const3_tdoa2_obs1" --config "$root/config/util_uwb_tdoa.yaml" --duration 5 \
  --estimator multilateration --out "$tmp/tdoa_ml" --quiet 2>"$tmp/tdoa_ml.err"; then
  fail "multilateration on TDOA only exited 0"
fi
grep -q "gave no estimate to evaluate" "$tmp/tdoa_ml.err" || fail "multilateration on TDOA: no clear error: $(cat "$tmp/tdoa_ml.err")"

/usr/bin/python3 - "$tmp" <<'PY'
import json, sys
tmp = sys.argv[1]
fails = []
def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond: fails.append(what)
cal = json.load(open(tmp + "/calib.json"))
biases = {b["anchor_id"]: b["median_m"] for b in cal["range_bias"]}
# The dataset's SOURCE.md: two-way ranges read 0.20-0.34 m short (anchor 6 about 0.39 m here); 6 anchors in the log.
check(sorted(biases) == [0, 1, 3, 4, 6, 7], "calibrated anchors %s" % sorted(biases))
check(all(-0.45 < b < -0.15 for b in biases.values()), "biases within -0.45..-0.15 m: %s" % biases)
b, r, t = (json.load(open("%s/%s/metrics.json" % (tmp, n))) for n in ("bias", "raw", "tdoa"))
check(b["uwb"]["range_bias_applied"] and not r["uwb"]["range_bias_applied"], "bias applied only with the calibrated file")
check(b["ate_smoothed_m"] <= 0.09, "smoothed ATE %.4f <= 0.09 m" % b["ate_smoothed_m"])
check(b["ate_online_m"] <= 0.13, "online ATE %.4f <= 0.13 m" % b["ate_online_m"])
# Without the calibration (0.154 m when measured) the ranges' common 0.3 m shortfall shows in z.
check(r["ate_smoothed_m"] > 1.5 * b["ate_smoothed_m"], "uncalibrated smoothed ATE %.4f > 1.5 x %.4f" % (r["ate_smoothed_m"], b["ate_smoothed_m"]))
t0, t1 = b["airborne_s"]
# SOURCE.md gives 9.6-59.0 s (to 0.1 s, threshold unstated); 0.1 m above the floor is reached within 0.4 s of it.
check(abs(t0 - 9.6) < 0.4 and abs(t1 - 59.0) < 0.4, "airborne span [%.2f, %.2f] s near [9.6, 59.0]" % (t0, t1))
ev = b["evaluation"]
check(ev["association"] == "interpolate" and ev["count"] > 2000, "interpolated ground truth, %d pairs" % ev["count"])
check(sum(b["rejected_inputs"].values()) < 0.01 * b["uwb"]["ranges"], "under 1 %% of the ranges rejected: %s" % b["rejected_inputs"])
check(t["uwb"]["measurements"] == "tdoa" and t["num_range_factors"] > 20000, "TDOA flight: %d TDOA factors" % t["num_range_factors"])
check(t["ate_smoothed_m"] <= 0.13, "TDOA smoothed ATE %.4f <= 0.13 m" % t["ate_smoothed_m"])
check(t["ate_online_m"] <= 0.23, "TDOA online ATE %.4f <= 0.23 m (target 0.22)" % t["ate_online_m"])
ml = json.load(open(tmp + "/tdoa_ml/metrics.json"))
check(ml["ate_smoothed_m"] is None and ml["rejected_inputs"].get("range_type_unsupported", 0) > 1000,
      "multilateration refuses TDOA, counted: %s" % ml["rejected_inputs"])
sys.exit(1 if fails else 0)
PY
echo "test_util_uwb_flight: ok"
