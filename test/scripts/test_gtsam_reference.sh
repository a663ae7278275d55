#!/usr/bin/env bash
# End-to-end check of the GTSAM iSAM2 reference harness: make a 20 s V1_01 problem (5 BSs, sigma 0.18 m, seed 1)
# with tools/make_test_problem.py, solve it with tools/gtsam_isam2.py (Cholesky and QR) and check the outputs.
# Needs the project's .venv (gtsam 4.3.0) and the EuRoC V1_01 files ($TIL_EUROC_DIR).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
PY="$ROOT/.venv/bin/python"
if [ ! -x "$PY" ] || ! "$PY" -c "import gtsam, numpy" 2>/dev/null; then
  echo "test_gtsam_reference: FAIL: no usable Python environment at $ROOT/.venv (gtsam, numpy);" \
       "run scripts/install_deps to create it" >&2
  exit 1
fi
EUROC=${TIL_EUROC_DIR:-$ROOT/data/euroc_V1_01_easy}
for f in imu0.csv groundtruth_ns.csv; do
  [ -f "$EUROC/$f" ] || { echo "test_gtsam_reference: FAIL: $EUROC/$f missing (set TIL_EUROC_DIR)" >&2; exit 1; }
done
work=$(mktemp -d "${TMPDIR:-/tmp}/til_gtsam_ref.XXXXXX")
trap 'rm -rf "$work"' EXIT

"$PY" "$ROOT/tools/make_test_problem.py" --euroc "$EUROC" --out "$work/problem" \
  --num-bs 5 --sigma 0.18 --seed 1 --duration 20
for fac in CHOLESKY QR; do
  "$PY" "$ROOT/tools/gtsam_isam2.py" "$work/problem" --out "$work/out_$fac" --factorization "$fac" \
    --gt "$EUROC/groundtruth_ns.csv"
done

# Bound: this exact problem gives ATE 0.127 m (E_x 0.033, E_y 0.021, E_z 0.120, online 0.226 m) with GTSAM 4.3.0;
# seeds 1..8 give 0.075-0.127 m (online 0.14-0.23 m), see docs/gtsam_reference.md. 0.25 m (online 0.5 m) is about
# twice the worst seed, so numeric drift across GTSAM/numpy versions does not trip it, while a graph that loses the
# ranges is caught: the same 20 s with no range factors (IMU only, unknown bias) ends at ATE 329 m.
"$PY" - "$work" <<'PYEOF'
import json, os, sys
work = sys.argv[1]
nodes = sum(1 for _ in open(os.path.join(work, "problem", "nodes.csv"))) - 1
fails = []
def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        fails.append(what)
for fac in ("CHOLESKY", "QR"):
  out = os.path.join(work, "out_" + fac)
  print("-- %s" % fac)
  t = json.load(open(os.path.join(out, "timing.json")))
  check(t["factorization"] == fac, "timing.json says factorization %s" % t["factorization"])
  for name in ("estimate_tum.txt", "online_tum.txt"):
      rows = [l.split() for l in open(os.path.join(out, name)) if l.strip()]
      check(len(rows) == nodes and all(len(r) == 8 for r in rows), "%s has %d rows of 8 numbers" % (name, nodes))
      [float(x) for r in rows for x in r]
  check(nodes == 201, "201 nodes in 20 s at 10 Hz (got %d)" % nodes)
  check(len(t["per_update_ms"]) == nodes, "per_update_ms has one entry per node")
  check(t["failed"] is False and t["failure"] is None and t["failed_at_node"] is None, "no solver failure")
  for k in ("mean_ms", "median_ms", "p95_ms", "max_ms", "total_s"):
      check(isinstance(t[k], float) and t[k] > 0, "timing field %s = %r" % (k, t[k]))
  check(t["gt_matched"] == nodes, "every node matched to ground truth within 20 ms")
  check(t["ate_m"] is not None and t["ate_m"] < 0.25, "smoothed ATE %.3f m < 0.25 m" % t["ate_m"])
  check(t["ate_online_m"] is not None and t["ate_online_m"] < 0.5, "online ATE %.3f m < 0.5 m" % t["ate_online_m"])
sys.exit(1 if fails else 0)
PYEOF
echo "test_gtsam_reference: PASS"
