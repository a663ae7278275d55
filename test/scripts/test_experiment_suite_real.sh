#!/usr/bin/env bash
# scripts/experiment --suite real (python/til_experiment/real.py, docs/util_uwb.md) on the first 20 s of the UTIL flights:
# results.json has its keys and every cell of every flight folder x estimators x bias handling, the estimators that
# cannot use a flight's measurements (multilateration on TDOA) or have no bias states (online bias, baselines) are
# "not applicable" rather than failures, the particle filter gives a result on TDOA, the summary has each
# estimator's median, maximum and diverged flights (the graph: none), report.md has the table and the figure is a
# PNG; on the two-way-ranging flight the graph with the static log's bias calibration beats the graph without it. Without the data the suite stops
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
# Every flight folder of the data (the static log is the calibration's): two-way ranging with three bias handlings.
import os
flights = sorted(f for f in os.listdir(res["util_dir"]) if f != "static_twr_log00" and
                 os.path.exists(os.path.join(res["util_dir"], f, "imu.csv")) and
                 (os.path.exists(os.path.join(res["util_dir"], f, "twr.csv")) or
                  os.path.exists(os.path.join(res["util_dir"], f, "tdoa.csv"))))
twr = [f for f in flights if os.path.exists(os.path.join(res["util_dir"], f, "twr.csv"))]
tdoa = [f for f in flights if f not in twr]
want = [(f, e, b) for f in twr for b in ("none", "calibrated", "online") for e in ests] + \
       [(f, e, "none") for f in tdoa for e in ests]
check(sorted(cells) == sorted(want) and "flight_twr_obs1" in twr and "const3_tdoa2_obs1" in tdoa,
      "the %d cells (%d flights x 4 estimators x bias handling)" % (len(want), len(flights)))
status = {k: c["status"] for k, c in cells.items()}
na = sorted(k for k, s in status.items() if s == "not applicable")
check(na == sorted([(f, "multilateration", "none") for f in tdoa] +
                   [(f, e, "online") for f in twr for e in ("eskf", "pf", "multilateration")]),
      "not applicable: %s" % na)
# A baseline may lose a flight (marked diverged, a result); the graph may not, and nothing may fail otherwise.
check(all(s in ("ok", "not applicable") or (s == "diverged" and k[1] != "graph") for k, s in status.items()),
      "no failed cell, no diverged graph: %s" % {k: s for k, s in status.items() if s not in ("ok", "not applicable")})
for f in tdoa:
    c = cells[(f, "multilateration", "none")]
    check(c["exit"] not in (None, 0) and "does not model TDOA" in c["note"] and c["ate_smoothed_m"] is None,
          "multilateration on TDOA (%s): exit %s, %s" % (f, c["exit"], c["note"][:60]))
    # The particle filter has a TDOA likelihood: a result on every TDOA flight.
    check(cells[(f, "pf", "none")]["status"] == "ok", "pf on TDOA (%s): %s" % (f, cells[(f, "pf", "none")]["status"]))
summ = res["summary"]
check(set(summ) == set(ests) and all(set(summ[e]) >= {"flights", "with_result", "diverged", "ate_smoothed_m",
                                                        "ate_online_m"} for e in ests), "summary per estimator")
check(summ["graph"]["flights"] == len(flights) and summ["graph"]["diverged"] == [],
      "graph: every flight, none diverged: %s" % summ["graph"])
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
lines = open(out + "/report.md").read().splitlines()
rows = [l for l in lines if any(l.startswith("| %s | " % f) for f in flights) and l.count("|") == 10]
check(len(rows) == len(want), "report.md table has %d rows (%d)" % (len(want), len(rows)))
# The time per flight (graph, no bias handling): one row per flight, a positive real-time factor beside each.
time_rows = [l for l in lines if any(l.startswith("| %s | " % f) for f in flights) and l.count("|") == 7]
check(len(time_rows) == len(flights), "report.md time table has %d rows (%d)" % (len(flights), len(time_rows)))
g = [c for c in res["cells"] if c["estimator"] == "graph" and c["bias"] == "none"]
check(all(c["realtime_factor"] > 0 and c["step_ms"]["max"] >= c["step_ms"]["median"] > 0 and
          c["online_duration_s"] > 10 for c in g), "graph cells carry step times and a real-time factor")
sys.exit(1 if fails else 0)
PY
echo "test_experiment_suite_real: ok"
