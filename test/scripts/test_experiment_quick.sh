#!/usr/bin/env bash
# End to end: scripts/experiment --quick (2 scenarios x 5 BSs x 2 TOA modes x 1 seed, 30 s of V1_01) produces every
# output file: report.md, results.json (one record per configuration, mode and seed, with the paper's value beside
# ours), results.csv, summary.csv/json, table2.csv, errors.csv, trajectories/, figures/*.png (valid, non-empty PNGs).
# Then: the second run takes every cell from the cache, a changed setting none. Also: bad input of the experiment and
# of its report and plot commands fails with errors that name the path.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
export TIL_BUILD_DIR=${TIL_BUILD_DIR:-$root/build}
euroc=${TIL_EUROC_DIR:-$root/data/euroc_V1_01_easy}
tmp=$(mktemp -d)
trap 'chmod -R u+w "$tmp" 2>/dev/null; rm -rf "$tmp"' EXIT
fail() { echo "test_experiment_quick: FAIL: $*" >&2; exit 1; }
expect_error() {  # expect_error NEEDLE CMD...: CMD must fail and its stderr must contain NEEDLE
  local needle=$1; shift
  if "$@" >"$tmp/out" 2>"$tmp/err"; then fail "succeeded: $*"; fi
  grep -qF -- "$needle" "$tmp/err" || fail "stderr of '$*' lacks '$needle': $(tail -3 "$tmp/err")"
}

out=$tmp/quick
"$root/scripts/experiment" --quick --data "$euroc" --out "$out" >"$tmp/log" 2>&1 || { cat "$tmp/log" >&2; fail "scripts/experiment --quick"; }
grep -q '\[  4/4\]' "$tmp/log" || fail "no progress line per run: $(head -5 "$tmp/log")"

for f in report.md results.json results.csv summary.csv summary.json table2.csv errors.csv sweep.log \
         figures/fig3_boxplot.png figures/fig4_trajectory.png figures/fig2_correlation.png figures/error_over_time.png \
         trajectories/mmmagic_indoor_los_refined_5bs.csv profiles/3gpp_38901_indoor_los_paper.csv; do
  [ -s "$out/$f" ] || fail "missing or empty: $f"
done
for p in "$out"/figures/*.png; do
  [ "$(head -c 8 "$p" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ] || fail "$p is not a PNG"
  [ "$(stat -c %s "$p")" -gt 5000 ] || fail "$p is suspiciously small"
done
for s in "## Table II" "## Table III: pose errors, paper TOA mode" "## Table III: pose errors, refined TOA mode" \
         "## Solver timing" "## Machine" "## Targets" "figures/fig3_boxplot.png"; do
  grep -qF "$s" "$out/report.md" || fail "report.md lacks '$s'"
done

/usr/bin/python3 - "$out/results.json" "$out/summary.json" <<'PY'
import json, math, sys
d = json.load(open(sys.argv[1]))
recs = d["records"]
assert len(recs) == 4 == d["num_runs"], len(recs)
keys = {(r["scenario"], r["mode"], r["num_bs"], r["seed"]) for r in recs}
want = {(s, m, 5, 1) for s in ("3gpp_38901_indoor_los", "mmmagic_indoor_los") for m in ("paper", "refined")}
assert keys == want, keys
for r in recs:
    assert r["ok"], r
    for traj in ("smoothed", "online"):
        e = r[traj]
        for k in ("ate_m", "ate_aligned_m", "rmse_xyz_m", "median_m", "max_m", "rot_rmse_roll_pitch_deg",
                  "rot_rmse_yaw_deg", "rpe_consecutive", "rpe_1s", "count", "unmatched"):
            assert k in e, (traj, k)
        assert 0 < e["ate_m"] < 5 and e["count"] > 250 and e["unmatched"] == 0, e
        assert e["ate_aligned_m"] <= e["ate_m"] + 1e-12
    p = r["paper"]
    assert p["ate_m"] in (0.2583, 0.1312), p
    assert abs(r["ratio_ate"] - r["smoothed"]["ate_m"] / p["ate_m"]) < 1e-6
    assert r["target_ate_m"] is not None and isinstance(r["target_met"], bool)
    assert len(r["toa"]) == 5 and all(t["count"] > 100 and t["paper_std_m"] > 0 for t in r["toa"])
    assert r["timing"]["updates"] > 250 and r["timing"]["median_ms"] > 0
    assert r["num_nodes"] >= 299
# The refined detector is much better than integer-sample picking on mmMAGIC (Table II std 0.18 m).
mm = {r["mode"]: r for r in recs if r["scenario"] == "mmmagic_indoor_los"}
assert max(t["std_m"] for t in mm["refined"]["toa"]) < 0.1, mm["refined"]["toa"]
assert 0.1 < max(t["std_m"] for t in mm["paper"]["toa"]) < 0.3, mm["paper"]["toa"]
assert d["machine"]["cpu"] and d["sweep_wall_s"] > 0 and d["timing_run"]["timing"]["updates"] > 250
s = json.load(open(sys.argv[2]))
assert len(s["table3"]) == 4 and len(s["table2"]) == 4
PY
[ "$(wc -l <"$out/results.csv")" -eq 5 ] || fail "results.csv should have a header and 4 lines"
cp "$out/results.json" "$tmp/first.json"

# The cells are cached by their inputs: the same command again runs none of them and gives the same records; a
# changed setting runs them again.
"$root/scripts/experiment" --quick --data "$euroc" --out "$out" --timing-run none >"$tmp/log2" 2>&1 \
  || { cat "$tmp/log2" >&2; fail "scripts/experiment --quick, again"; }
[ "$(grep -c '(cached)' "$tmp/log2")" -eq 4 ] || fail "the second run did not take its 4 runs from the cache: $(cat "$tmp/log2")"
cp "$out/results.json" "$tmp/cached.json"
"$root/scripts/experiment" --quick --data "$euroc" --out "$out" --timing-run none --set range_gate_sigmas=4 \
  >"$tmp/log3" 2>&1 || { cat "$tmp/log3" >&2; fail "scripts/experiment --quick --set"; }
! grep -q '(cached)' "$tmp/log3" || fail "a changed setting was taken from the cache: $(cat "$tmp/log3")"
/usr/bin/python3 - "$tmp/first.json" "$tmp/cached.json" "$out/results.json" <<'PY'
import json, sys
first, cached, changed = (json.load(open(p)) for p in sys.argv[1:])
strip = lambda d: [{k: v for k, v in r.items() if k not in ("wall_s",)} for r in d["records"]]
assert strip(first) == strip(cached), "the cached records differ from the first run's"
assert cached["cells_cached"] == 4 == cached["cells"] and first["cells_cached"] == 0, (first["cells_cached"], cached["cells_cached"])
assert changed["estimator_settings"] == {"range_gate_sigmas": "4"}, changed["estimator_settings"]
PY

# Bad input: errors that name the path, never a result.
expect_error "--out" "$root/scripts/experiment" --quick
expect_error "$tmp/nodata" "$root/scripts/experiment" --quick --data "$tmp/nodata" --out "$tmp/x"
mkdir -p "$tmp/ro" && chmod a-w "$tmp/ro"
if [ "$(id -u)" != 0 ]; then
  expect_error "$tmp/ro/res" "$root/scripts/experiment" --quick --out "$tmp/ro/res"
fi
printf 'x' >"$tmp/file"
expect_error "$tmp/file/res" "$root/scripts/experiment" --quick --out "$tmp/file/res"
expect_error "unknown scenario" "$root/scripts/experiment" --out "$tmp/y" --scenarios foo
expect_error "unknown scenario" "$TIL_BUILD_DIR/devel/lib/toa_imu_localization/paper_cell" --out "$tmp/y" --scenario foo
expect_error "$tmp/missing" "$root/scripts/experiment" --suite report "$tmp/missing"
expect_error "$tmp/missing" "$root/scripts/experiment" --suite plots "$tmp/missing"
mkdir -p "$tmp/empty"
expect_error "$tmp/empty/results.json" "$root/scripts/experiment" --suite report "$tmp/empty"
expect_error "$tmp/empty/errors.csv" "$root/scripts/experiment" --suite plots "$tmp/empty"
echo "test_experiment_quick: ok"
