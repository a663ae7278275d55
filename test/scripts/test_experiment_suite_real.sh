#!/usr/bin/env bash
# scripts/experiment --suite real (tools/sweep.py real, docs/util_uwb.md) on the first 20 s of the UTIL flights:
# results.json has its keys and every cell of flights x estimators x bias handling, the estimators that cannot use a
# flight's measurements (PF and multilateration on TDOA) or have no bias states (online bias, baselines) are "not
# applicable" rather than failures, report.md has the table and the figure is a PNG; on the two-way-ranging flight
# the graph with the static log's bias calibration beats the graph without it. Without the data the suite stops
# with exit 1 and a message naming the folder; the rest SKIPs (exit 77): the data is not part of the repository.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
export TIL_BUILD_DIR=${TIL_BUILD_DIR:-$root/build}
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail() { echo "test_experiment_suite_real: FAIL: $*" >&2; exit 1; }

# No data: a benchmark, so a clear error and a non-zero exit, not an empty report.
rc=0; "$root/scripts/experiment" --suite real --util-dir "$tmp/no_such_dir" --out "$tmp/none" >/dev/null 2>"$tmp/err" || rc=$?
[ $rc = 1 ] || fail "--suite real without the data exited $rc, expected 1"
grep -q "no_such_dir lacks static_twr_log00" "$tmp/err" || fail "no clear message without the data: $(cat "$tmp/err")"
[ ! -e "$tmp/none/results.json" ] || fail "results.json written without the data"
rc=0; "$root/scripts/experiment" --suite nonesuch --out "$tmp/x" >/dev/null 2>"$tmp/err" || rc=$?
[ $rc = 2 ] && grep -q "unknown --suite 'nonesuch'" "$tmp/err" || fail "unknown suite: exit $rc, $(cat "$tmp/err")"

source "$root/test/scripts/util_uwb_data.sh"
if [ -z "$util_dir" ]; then
  echo "test_experiment_suite_real: SKIP: no UTIL UWB data (set TIL_UTIL_UWB_DIR, or put it at ../shared/data/util_uwb)"
  exit 77
fi
out=$tmp/real
"$root/scripts/experiment" --suite real --util-dir "$util_dir" --duration 20 --out "$out" >"$tmp/log" 2>&1 \
  || { tail -20 "$tmp/log" >&2; fail "scripts/experiment --suite real --duration 20 (exit non-zero)"; }
for f in report.md results.json figures/real_ate.png calibration/bias.yaml; do [ -s "$out/$f" ] || fail "missing or empty: $f"; done
[ "$(head -c 8 "$out/figures/real_ate.png" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ] || fail "real_ate.png is not a PNG"

/usr/bin/python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
fails = []
def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond: fails.append(what)
res = json.load(open(out + "/results.json"))
check(set(res) >= {"suite", "command", "util_dir", "duration_s", "estimators", "calibration", "cells"},
      "results.json keys: %s" % sorted(res))
check(res["suite"] == "real" and res["duration_s"] == 20 and "--suite real" in res["command"], "suite, duration, command")
cell_keys = {"flight", "measurements", "estimator", "bias", "config", "status", "exit", "note", "ate_smoothed_m",
             "ate_online_m", "ate_odometry_m"}
check(all(set(c) >= cell_keys for c in res["cells"]), "every cell has %s" % sorted(cell_keys))
cells = {(c["flight"], c["estimator"], c["bias"]): c for c in res["cells"]}
ests = ["graph", "eskf", "pf", "multilateration"]
want = [("flight_twr_obs1", e, b) for b in ("none", "calibrated", "online") for e in ests] + \
       [("const3_tdoa2_obs1", e, "none") for e in ests]
check(sorted(cells) == sorted(want), "the 16 cells (2 flights x 4 estimators x bias handling)")
status = {k: c["status"] for k, c in cells.items()}
na = sorted(k for k, s in status.items() if s == "not applicable")
check(na == sorted([("const3_tdoa2_obs1", "multilateration", "none"), ("const3_tdoa2_obs1", "pf", "none")] +
                   [("flight_twr_obs1", e, "online") for e in ("eskf", "pf", "multilateration")]),
      "not applicable: %s" % na)
check(all(s in ("ok", "not applicable") for s in status.values()), "no failed cell: %s" % status)
for k in [("const3_tdoa2_obs1", "multilateration", "none"), ("const3_tdoa2_obs1", "pf", "none")]:
    c = cells[k]
    check(c["exit"] not in (None, 0) and "does not model TDOA" in c["note"] and c["ate_smoothed_m"] is None,
          "%s on TDOA: exit %s, %s" % (k[1], c["exit"], c["note"][:60]))
for k, c in cells.items():
    if c["status"] == "ok":
        check(c["exit"] == 0 and all(isinstance(c[m], float) and 0 < c[m] < 5 for m in ("ate_smoothed_m", "ate_online_m")),
              "%s: ATE %.4f / %.4f m" % ("/".join(k), c["ate_smoothed_m"], c["ate_online_m"]))
check(all(isinstance(cells[("flight_twr_obs1", "graph", b)]["ate_odometry_m"], float) for b in ("none", "calibrated")),
      "the graph reports ate_odometry_m")
cal, raw = cells[("flight_twr_obs1", "graph", "calibrated")], cells[("flight_twr_obs1", "graph", "none")]
# Measured on these 20 s: 0.064 m calibrated, 0.164 m without (0.39x; whole flight 0.069 / 0.168 m). The
# deterministic run (recorded ranges) leaves only floating-point differences between builds, so 0.7x keeps a wide
# margin while still failing if the calibration stops being applied (ratio 1) or the 0.3 m shortfall is not removed.
check(cal["ate_smoothed_m"] < 0.7 * raw["ate_smoothed_m"], "graph, TWR: calibrated %.4f m < 0.7 x uncalibrated %.4f m"
      % (cal["ate_smoothed_m"], raw["ate_smoothed_m"]))
check(len(res["calibration"]["range_bias"]) == 6, "calibration of the 6 anchors of the static log")
rows = [l for l in open(out + "/report.md") if l.startswith("| flight_twr_obs1 ") or l.startswith("| const3_tdoa2_obs1 ")]
check(len(rows) == 16, "report.md table has 16 rows (%d)" % len(rows))
sys.exit(1 if fails else 0)
PY
echo "test_experiment_suite_real: ok"
