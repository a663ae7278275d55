#!/usr/bin/env bash
# scripts/compare_baselines --quick: every estimator runs on 15 s of the synthetic flight and the table, the JSON
# and the plot are written; offline_run --estimator rejects bad names and --set keys.
set -eo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
"$ROOT/scripts/compare_baselines" --quick --out "$OUT/cmp" >"$OUT/log" 2>&1 || { cat "$OUT/log"; exit 1; }
for f in baselines.md baselines.json baselines_ate.png; do
  [ -s "$OUT/cmp/$f" ] || { echo "missing $f"; exit 1; }
done
/usr/bin/python3 - "$OUT/cmp/baselines.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
s = d["summary"]
for e in ("graph", "eskf", "pf", "multilateration"):
    assert e in s, e
    assert s[e]["failed_runs"] == 0, (e, s[e])
    assert s[e]["ate_m"] is not None and s[e]["ate_m"] < 1.5, (e, s[e]["ate_m"])
    assert s[e]["cpu_s"] > 0 and s[e]["max_rss_mb"] > 1, e
assert s["multilateration"]["rpe_r_deg"] is None
print("ok", {e: round(v["ate_m"], 3) for e, v in s.items()})
PY
BIN="${TIL_BUILD_DIR:-$ROOT/build}/devel/lib/toa_imu_localization/offline_run"
if "$BIN" --estimator bogus --out "$OUT/x" 2>/dev/null; then echo "bogus estimator accepted"; exit 1; fi
if "$BIN" --estimator pf --set nosuchkey=1 --duration 2 --out "$OUT/y" 2>"$OUT/err"; then echo "bad key accepted"; exit 1; fi
grep -q "no setting 'nosuchkey'" "$OUT/err" || { cat "$OUT/err"; exit 1; }
echo "test_compare_baselines: ok"
