#!/usr/bin/env bash
# The evaluate and make_synthetic command lines: help, JSON keys, EuRoC/TUM detection, and errors that name the file.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build=${TIL_BUILD_DIR:-$root/build}
tools=$build/devel/lib/toa_imu_localization
euroc=${TIL_EUROC_DIR:-$root/data/euroc_V1_01_easy}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "test_evaluate_cli: FAIL: $*" >&2; exit 1; }
expect_error() {  # expect_error NEEDLE CMD...: CMD must fail and its stderr must contain NEEDLE
  local needle=$1; shift
  if "$@" >"$tmp/out" 2>"$tmp/err"; then fail "succeeded: $*"; fi
  grep -qF -- "$needle" "$tmp/err" || fail "stderr of '$*' lacks '$needle': $(cat "$tmp/err")"
}

"$tools/evaluate" --help | grep -q -- "--assoc" || fail "evaluate --help"
"$tools/make_synthetic" --help | grep -q -- "--no-noise" || fail "make_synthetic --help"
expect_error "--out DIR is required" "$tools/make_synthetic"
expect_error "unknown option" "$tools/evaluate" --bogus
expect_error "--assoc must be" "$tools/evaluate" --gt a --est b --assoc cubic

# EuRoC ASL ground truth against the TUM copy of the same poses (the .csv holds TUM text): zero error.
"$tools/evaluate" --gt "$euroc/groundtruth_ns.csv" --est "$euroc/groundtruth.csv" --out "$tmp/m.json" >/dev/null
for k in ate_m rmse_xyz_m mean_m median_m max_m rot_rmse_deg rot_rmse_roll_pitch_deg rot_rmse_yaw_deg \
         rpe_consecutive rpe_1s count aligned; do
  grep -q "\"$k\"" "$tmp/m.json" || fail "key $k missing from the JSON"
done
# Read as JSON (the text layout is nlohmann's: 0 may print as 0.0, arrays one number a line).
jget() { /usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$1" "$2"; }
[ "$(jget "$tmp/m.json" ate_m)" = 0.0 ] || fail "identical poses should give ate_m 0: $(head -3 "$tmp/m.json")"
[ "$(jget "$tmp/m.json" count)" = 28712 ] || fail "expected 28712 pairs"
# A dataset folder works as --gt.
"$tools/evaluate" --gt "$euroc" --est "$euroc/groundtruth.csv" --assoc interpolate >/dev/null || fail "--gt DIR"

# Errors name the file (and line).
printf '1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n' >"$tmp/bad.txt"
expect_error "$tmp/bad.txt:2:" "$tools/evaluate" --gt "$euroc/groundtruth.csv" --est "$tmp/bad.txt"
expect_error "$tmp/missing.txt" "$tools/evaluate" --gt "$tmp/missing.txt" --est "$euroc/groundtruth.csv"
printf '5.0 0 0 0 0 0 0 1\n4.0 0 0 0 0 0 0 1\n' >"$tmp/unsorted.txt"
expect_error "not sorted" "$tools/evaluate" --gt "$euroc/groundtruth.csv" --est "$tmp/unsorted.txt"
expect_error "$tmp/unsorted.txt" "$tools/evaluate" --gt "$euroc/groundtruth.csv" --est "$tmp/unsorted.txt"
printf '5.0 0 0 0 0 0 0 1\n6.0 0 0 0 0 0 0 1\n' >"$tmp/early.txt"
expect_error "do not overlap" "$tools/evaluate" --gt "$euroc/groundtruth.csv" --est "$tmp/early.txt"
expect_error "$tmp/nodir/m.json" "$tools/evaluate" --gt "$euroc/groundtruth_ns.csv" --est "$euroc/groundtruth.csv" \
  --out "$tmp/nodir/m.json"
# Duplicated stamps are an error naming the file.
printf '5.0 0 0 0 0 0 0 1\n5.0 0 0 0 0 0 0 1\n' >"$tmp/dup.txt"
expect_error "duplicated stamp" "$tools/evaluate" --gt "$tmp/dup.txt" --est "$euroc/groundtruth.csv"
expect_error "$tmp/dup.txt" "$tools/evaluate" --gt "$tmp/dup.txt" --est "$euroc/groundtruth.csv"
# Ground truth with a gap: the estimates inside it are left out, counted in the JSON and warned about on stderr.
awk 'NR % 20 == 2 && NR < 4000' "$euroc/groundtruth.csv" >"$tmp/est10hz.txt"
awk 'NR < 600 || (NR > 1400 && NR < 4200)' "$euroc/groundtruth.csv" >"$tmp/gt_gap.txt"
"$tools/evaluate" --gt "$tmp/gt_gap.txt" --est "$tmp/est10hz.txt" >"$tmp/gap.json" 2>"$tmp/gap.err" || fail "gap run"
n_unmatched=$(jget "$tmp/gap.json" unmatched)
[ "$n_unmatched" -ge 38 ] && [ "$n_unmatched" -le 42 ] || fail "expected ~40 unmatched poses in the gap, got '$n_unmatched'"
grep -q "warning: $n_unmatched of 200 poses of $tmp/est10hz.txt have no ground truth" "$tmp/gap.err" \
  || fail "no counted warning about the gap: $(cat "$tmp/gap.err")"
# A non-writable output path (a folder that is a file) is an error naming it.
printf 'x' >"$tmp/plainfile"
expect_error "$tmp/plainfile/m.json" "$tools/evaluate" --gt "$euroc/groundtruth_ns.csv" --est "$euroc/groundtruth.csv" \
  --out "$tmp/plainfile/m.json"
# Per-pose CSV: one line per associated pair, the header named in --help.
"$tools/evaluate" --gt "$tmp/gt_gap.txt" --est "$tmp/est10hz.txt" --csv "$tmp/gap.csv" >/dev/null 2>&1 || fail "--csv"
head -1 "$tmp/gap.csv" | grep -qx "t_s,err_x_m,err_y_m,err_z_m,err_m,rot_err_deg" || fail "CSV header: $(head -1 "$tmp/gap.csv")"
[ "$(($(wc -l <"$tmp/gap.csv") - 1))" -eq "$((200 - n_unmatched))" ] || fail "CSV should have $((200 - n_unmatched)) rows"
expect_error "$tmp/plainfile/e.csv" "$tools/evaluate" --gt "$euroc/groundtruth_ns.csv" --est "$euroc/groundtruth.csv" \
  --csv "$tmp/plainfile/e.csv"
echo "test_evaluate_cli: ok"
