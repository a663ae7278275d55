#!/usr/bin/env bash
# scripts/experiment --suite robust (python/til_experiment/robust.py, docs/experiment.md) on the first 20 s of V1_01 with one
# NLOS scenario (inh_mixed_office_400mhz, refined mode, 5 BSs, seed 1): results.json has its keys and the 6 cells
# (the graph with each robust kernel, the three baselines without one), report.md the table, the figure is a PNG,
# and the Cauchy kernel beats no kernel on these NLOS ranges. Bad input (a missing dataset, an unknown scenario)
# fails with exit 1 and a message naming it. SKIPs (exit 77) without data/euroc_V1_01_easy.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
export TIL_BUILD_DIR=${TIL_BUILD_DIR:-$root/build}
euroc=${TIL_EUROC_DIR:-$root/data/euroc_V1_01_easy}
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail() { echo "test_experiment_suite_robust: FAIL: $*" >&2; exit 1; }

rc=0; "$root/scripts/experiment" --suite robust --data "$tmp/no_such_dir" --out "$tmp/x" >/dev/null 2>"$tmp/err" || rc=$?
[ $rc = 1 ] && grep -q "no_such_dir does not exist" "$tmp/err" || fail "missing dataset: exit $rc, $(cat "$tmp/err")"
if [ ! -d "$euroc" ]; then
  echo "test_experiment_suite_robust: SKIP: no EuRoC V1_01 at $euroc (scripts/install_deps, or TIL_EUROC_DIR)"
  exit 77
fi
rc=0; "$root/scripts/experiment" --suite robust --data "$euroc" --scenarios no_such_scenario --out "$tmp/x" >/dev/null 2>"$tmp/err" || rc=$?
[ $rc = 1 ] && grep -q "config/scenarios/no_such_scenario.yaml" "$tmp/err" || fail "unknown scenario: exit $rc, $(cat "$tmp/err")"

out=$tmp/robust
"$root/scripts/experiment" --suite robust --data "$euroc" --scenarios inh_mixed_office_400mhz --duration 20 \
  --out "$out" >"$tmp/log" 2>&1 || { tail -20 "$tmp/log" >&2; fail "scripts/experiment --suite robust (exit non-zero)"; }
for f in report.md results.json figures/robust_ate.png; do [ -s "$out/$f" ] || fail "missing or empty: $f"; done
[ "$(head -c 8 "$out/figures/robust_ate.png" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ] || fail "not a PNG"

/usr/bin/python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
fails = []
def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond: fails.append(what)
res = json.load(open(out + "/results.json"))
check(set(res) >= {"suite", "command", "data", "bs_file", "num_bs", "mode", "seed", "duration_s",
                   "range_robust_threshold", "scenarios", "kernels", "estimators", "cells"}, "results.json keys: %s" % sorted(res))
check(res["suite"] == "robust" and res["mode"] == "refined" and res["duration_s"] == 20, "suite, mode, duration")
keys = {"scenario", "estimator", "kernel", "status", "exit", "note", "ate_smoothed_m", "ate_online_m", "ate_odometry_m"}
check(all(set(c) >= keys for c in res["cells"]), "every cell has %s" % sorted(keys))
cells = {(c["estimator"], c["kernel"]): c for c in res["cells"]}
check(sorted(cells) == sorted([("graph", k) for k in ("none", "huber", "cauchy")] +
                              [(e, "-") for e in ("eskf", "pf", "multilateration")]), "the 6 cells: %s" % sorted(cells))
check(all(c["status"] == "ok" and c["exit"] == 0 and 0 < c["ate_smoothed_m"] < 20 for c in res["cells"]),
      "every cell ran: %s" % {k: (c["status"], c["ate_smoothed_m"]) for k, c in cells.items()})
check(all(cells[("graph", k)]["settings"]["range_robust_kernel"] == k for k in ("none", "huber", "cauchy")),
      "the graph's cells set range_robust_kernel")
none, cauchy = cells[("graph", "none")]["ate_smoothed_m"], cells[("graph", "cauchy")]["ate_smoothed_m"]
# Measured on these 20 s: 0.114 m with Cauchy, 0.205 m without a kernel (0.56x; the NLOS links are late by 1.2-1.9 m,
# docs/radio.md). Seeded ranges: only floating-point differences between builds, so 0.8x is a wide margin that
# still fails if the kernel stops down-weighting the late ranges.
check(cauchy < 0.8 * none, "graph smoothed ATE: Cauchy %.4f m < 0.8 x no kernel %.4f m" % (cauchy, none))
# NLOS detection of the graph's cells against the signal layer's LOS truth: InH 400 MHz has 40 % NLOS links
# (docs/radio.md), so every cell has truth and NLOS ranges; the counts add up; the baselines report none.
for k in ("none", "huber", "cauchy"):
    nd = cells[("graph", k)].get("nlos_detection") or {}
    n = nd.get("ranges_with_truth") or 0
    parts = sum(nd.get(f, 0) for f in ("true_positive", "false_positive", "false_negative", "true_negative"))
    check(n > 0 and parts == n and nd["true_positive"] + nd["false_negative"] > 0,
          "graph %s: nlos_detection counts %s" % (k, nd))
    check(nd.get("recall") is not None and 0.0 <= nd["recall"] <= 1.0, "graph %s: recall %s" % (k, nd.get("recall")))
check(all(cells[(e, "-")]["nlos_detection"] is None for e in ("eskf", "pf", "multilateration")),
      "the baselines have no nlos_detection")
rows = [l for l in open(out + "/report.md") if l.startswith("| inh_mixed_office_400mhz ")]
check(len(rows) == 6, "report.md table has 6 rows (%d)" % len(rows))
sys.exit(1 if fails else 0)
PY
echo "test_experiment_suite_robust: ok"
