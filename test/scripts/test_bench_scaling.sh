#!/usr/bin/env bash
# scripts/bench_scaling in both modes on short synthetic flights generated as they are consumed: the JSON keys users
# script, the same flight in both, and the bounded mode's memory flat (what the day-long figure in
# docs/results/gtsam.md rests on) where the full smoother's grows. No timing is asserted (a shared machine).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
export TIL_BUILD_DIR=${TIL_BUILD_DIR:-$root/build}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$root/scripts/bench_scaling" --duration 600 --out "$tmp/full.json" >"$tmp/full.txt"
"$root/scripts/bench_scaling" --duration 600 --bounded --out "$tmp/bounded.json" >"$tmp/bounded.txt"
cat "$tmp/full.txt" "$tmp/bounded.txt"
if "$root/scripts/bench_scaling" --duration 600 --window 0 >/dev/null 2>"$tmp/err"; then
  echo "test_bench_scaling: --window 0 was accepted"; exit 1
fi
grep -q "window > 0" "$tmp/err" || { cat "$tmp/err"; exit 1; }
/usr/bin/python3 - "$tmp" <<'PY'
import json, math, sys
tmp = sys.argv[1]
full, bnd = (json.load(open("%s/%s.json" % (tmp, n))) for n in ("full", "bounded"))
keys = {"duration_s", "num_nodes", "bounded", "window_s", "first_median_ms", "last_median_ms", "median_ratio",
        "first_max_ms", "last_max_ms", "max_ms", "max_update", "peak_rss_mb", "rss_first_tenth_mb", "ate_smoothed_m",
        "ate_online_m", "wall_s"}
bad = []
for name, d in (("full", full), ("bounded", bnd)):
    if set(d) != keys:
        bad.append("%s: keys %s" % (name, sorted(set(d) ^ keys)))
    # 5 stations at 0.18 m: decimetres at worst; a diverged run is metres.
    if not (d["ate_smoothed_m"] < 0.3 and d["ate_online_m"] < 0.3):
        bad.append("%s: ATE %r / %r" % (name, d["ate_smoothed_m"], d["ate_online_m"]))
    # The worst of all updates is at least the worst of either tenth, and one of the flight's updates.
    if not (d["max_ms"] >= max(d["first_max_ms"], d["last_max_ms"]) and 0 <= d["max_update"] < d["num_nodes"]):
        bad.append("%s: max_ms %r (update %r) against the tenths' %r / %r" % (name, d["max_ms"], d["max_update"],
                                                                         d["first_max_ms"], d["last_max_ms"]))
if full["num_nodes"] != bnd["num_nodes"] or full["num_nodes"] != 6001:
    bad.append("nodes %r / %r, expected 6001 (600 s at 10 Hz)" % (full["num_nodes"], bnd["num_nodes"]))
if full["bounded"] or not bnd["bounded"] or bnd["window_s"] != 5.0 or full["window_s"] is not None:
    bad.append("bounded / window_s: %r %r / %r %r" % (full["bounded"], full["window_s"], bnd["bounded"], bnd["window_s"]))
# The online estimate is the same flight's newest node in both modes (the window holds 50 nodes): within 5 %.
if abs(bnd["ate_online_m"] - full["ate_online_m"]) > 0.05 * full["ate_online_m"]:
    bad.append("online ATE bounded %r vs full %r" % (bnd["ate_online_m"], full["ate_online_m"]))
# Memory: the full smoother holds about 15 kB per node, so it grows by tens of MB over the 5400 nodes after the first
# tenth; the bounded mode holds a window of 50 nodes and grows by less than 4 MB (allocator slack; 0.1 MB or less measured).
grow_full = full["peak_rss_mb"] - full["rss_first_tenth_mb"]
grow_bnd = bnd["peak_rss_mb"] - bnd["rss_first_tenth_mb"]
if not grow_full > 20.0:
    bad.append("the full smoother grew by %.1f MB only: the check would not tell the modes apart" % grow_full)
if not grow_bnd < 4.0:
    bad.append("the bounded mode grew by %.1f MB after the first tenth" % grow_bnd)
for b in bad:
    print("test_bench_scaling: FAIL:", b)
print("memory growth after the first tenth: full %.1f MB, bounded %.1f MB" % (grow_full, grow_bnd))
sys.exit(1 if bad else 0)
PY
