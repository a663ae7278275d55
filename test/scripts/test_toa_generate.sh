#!/usr/bin/env bash
# End-to-end check of tools/toa_generate: --help, bad input named in the error, CSV + stats.json written,
# same seed -> identical CSV. Runs the built binary directly (TIL_BUILD_DIR set by ctest).
set -euo pipefail
bin="${TIL_BUILD_DIR:?}/devel/lib/toa_imu_localization/toa_generate"
data="${TIL_EUROC_DIR:-$(cd "$(dirname "$0")/../.." && pwd)/data/euroc_V1_01_easy}"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
"$bin" --help | grep -q -- "--scenario" || fail "--help"
if "$bin" --data "$data" --scenario nope 2>"$tmp/err"; then fail "unknown scenario accepted"; fi
grep -q "scenario = 'nope'" "$tmp/err" || fail "unknown scenario not named: $(cat "$tmp/err")"
if "$bin" --data "$data" --scenario mmmagic_indoor_los --snr-db nan 2>"$tmp/err"; then fail "NaN SNR accepted"; fi
grep -q "snr_db" "$tmp/err" || fail "NaN SNR not named: $(cat "$tmp/err")"
[ -f "$data/groundtruth_ns.csv" ] || fail "no V1_01 ground truth at $data"
head -2001 "$data/groundtruth_ns.csv" > "$tmp/gt.csv"   # 10 s of ground truth keeps the test fast
mkdir "$tmp/d"; cp "$tmp/gt.csv" "$tmp/d/groundtruth_ns.csv"
for i in 1 2; do
  "$bin" --data "$tmp/d" --scenario 3gpp_38901_indoor_los --num-bs 3 --mode refined --seed 4 --out "$tmp/r$i.csv" >"$tmp/out$i"
done
cmp -s "$tmp/r1.csv" "$tmp/r2.csv" || fail "same seed, different CSV"
rows=$(( $(wc -l < "$tmp/r1.csv") - 1 ))   # ~10 s at 5 Hz: 50 or 51 epochs, 3 BSs each
{ [ $((rows % 3)) -eq 0 ] && [ "$rows" -ge 150 ] && [ "$rows" -le 153 ]; } || fail "expected 3 BSs x 50-51 epochs, got $rows rows"
grep -q '"per_bs"' "$tmp/r1.stats.json" || fail "stats.json"
grep -q "TOA#3" "$tmp/out1" || fail "table not printed"
"$bin" --data "$tmp/d" --scenario mmmagic_indoor_los --mode refined --no-multipath --out "$tmp/l.csv" >/dev/null
grep -q crlb_std_m "$tmp/l.stats.json" || fail "CRLB missing with --no-multipath"
# Realistic scenario: old CSV columns first, report columns after; TDOA gives one row per BS but the reference;
# --figures writes the three PNGs; a bad --los-mode is named.
old_cols="seed,t_s,bs_id,range_m,true_range_m,error_m,sigma_m,detected,first_is_strongest,peak_index,quality"
"$bin" --data "$tmp/d" --scenario inh_mixed_office_400mhz --mode refined --out "$tmp/g.csv" >"$tmp/gout"
head -1 "$tmp/g.csv" | grep -q "^$old_cols,type,ref_bs_id,los," || fail "CSV header: $(head -1 "$tmp/g.csv")"
grep -q '"nlos"' "$tmp/g.stats.json" || fail "stats.json has no LOS/NLOS records"
grep -q "^all " "$tmp/gout" || fail "pooled LOS/NLOS row not printed"
"$bin" --data "$tmp/d" --scenario inh_mixed_office_400mhz --measurement-type tdoa --out "$tmp/t.csv" >/dev/null
trows=$(( $(wc -l < "$tmp/t.csv") - 1 ))
{ [ $((trows % 4)) -eq 0 ] && [ "$trows" -ge 200 ] && [ "$trows" -le 204 ]; } || fail "tdoa: expected 4 x 50-51 rows, got $trows"
awk -F, 'NR > 1 && ($12 != "tdoa" || $13 != 1) { bad = 1 } END { exit bad }' "$tmp/t.csv" || fail "tdoa rows not typed / referenced to BS1"
if "$bin" --data "$tmp/d" --scenario inh_mixed_office_400mhz --los-mode sometimes 2>"$tmp/err"; then fail "bad --los-mode accepted"; fi
grep -q "sometimes" "$tmp/err" || fail "bad --los-mode not named"
if /usr/bin/python3 -c "import matplotlib, yaml" 2>/dev/null || [ -n "${TIL_PYTHON:-}" ]; then
  # The tool writes the figures' data, its wrapper draws them (tools/plot_radio.py).
  "$(dirname "$0")/../../scripts/toa_generate" --data "$tmp/d" --scenario inh_mixed_office_400mhz --figures "$tmp/fig" >/dev/null
  [ -s "$tmp/fig/figures.json" ] || fail "--figures: no figures.json"
  for f in room_los range_error_hist snr_time; do [ -s "$tmp/fig/$f.png" ] || fail "--figures: no $f.png"; done
else
  echo "SKIP: --figures (no python3 with matplotlib and yaml)"
fi
echo "PASS"
