#!/usr/bin/env bash
# offline_run on a deployment other than the paper's: config/deployments/square_6bs.yaml (six BSs on a square
# around the Vicon room, six heights), 5G TOA ranges (mmMAGIC, refined detection) on the first 20 s of the
# embedded V1_01 data. Checks that the run uses the file's stations (count, ids, positions in the dumped problem,
# measured ranges consistent with those positions) and that the result is written and sane. Also checks that a
# bad --bs-file / --num-bs is an error naming the file.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
bin=${TIL_BUILD_DIR:-$root/build}/devel/lib/toa_imu_localization/offline_run
data=${TIL_EUROC_DIR:-$root/data/euroc_V1_01_easy}
dep=$root/config/deployments/square_6bs.yaml
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail() { echo "test_offline_run_deployment: FAIL: $*" >&2; exit 1; }

# grep reads the whole text (no -q): with pipefail, -q stopping early could end the writer by SIGPIPE
"$bin" --help | grep -- "--bs-file" >/dev/null || fail "--help does not document --bs-file"
# A bad deployment file and a K beyond the file are errors that name the file.
printf 'base_stations:\n  - {id: 1, position_m: [0, 0, 1], prs_id: 1, comb_offset: 0, colour: red}\n' >"$tmp/bad.yaml"
if "$bin" --bs-file "$tmp/bad.yaml" --duration 1 --out "$tmp/bad" 2>"$tmp/err"; then fail "bad --bs-file accepted"; fi
grep -q "$tmp/bad.yaml:2: base station #1 (id 1): unknown key 'colour'" "$tmp/err" || fail "bad file not named: $(cat "$tmp/err")"
if "$bin" --bs-file "$dep" --num-bs 7 --duration 1 --out "$tmp/bad" 2>"$tmp/err"; then fail "--num-bs 7 of 6 accepted"; fi
grep -q -- "--num-bs 7 is not in 1..6 ($dep has 6 base stations" "$tmp/err" || fail "--num-bs 7 not explained: $(cat "$tmp/err")"
# --bs-ids chooses stations by id, in the given order (the ROS nodes' bs_ids); an id the file lacks is named.
if "$bin" --bs-file "$dep" --bs-ids 2,9 --duration 1 --out "$tmp/bad" 2>"$tmp/err"; then fail "--bs-ids 2,9 of 1..6 accepted"; fi
grep -q -- "--bs-ids: no base station with id 9 in $dep" "$tmp/err" || fail "--bs-ids 9 not explained: $(cat "$tmp/err")"
"$bin" --data "$data" --bs-file "$dep" --bs-ids 5,2,3 --duration 3 --out "$tmp/ids" --quiet
/usr/bin/python3 -c "
import json, sys
ids = [b['id'] for b in json.load(open('$tmp/ids/problem/problem.json'))['base_stations']]
m = json.load(open('$tmp/ids/metrics.json'))
sys.exit(0 if ids == [5, 2, 3] and m['num_bs'] == 3 else 'stations %r, num_bs %r' % (ids, m['num_bs']))
" || fail "--bs-ids 5,2,3: not the stations given"

"$bin" --data "$data" --bs-file "$dep" --duration 20 --scenario mmmagic_indoor_los --mode refined --seed 1 \
  --out "$tmp/run" --quiet
/usr/bin/python3 - "$tmp/run" "$dep" <<'PYEOF'
import json, math, os, sys
run, dep = sys.argv[1], sys.argv[2]
fails = []
def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        fails.append(what)
m = json.load(open(os.path.join(run, "metrics.json")))
prob = json.load(open(os.path.join(run, "problem", "problem.json")))
# The six stations of the file, in file order (parsed here with plain text handling of the flow mappings).
expected = {1: (-4.5, -4.5, 0.5), 2: (4.5, -4.5, 3.0), 3: (4.5, 4.5, 1.0), 4: (-4.5, 4.5, 2.5), 5: (0.0, -4.5, 3.5),
            6: (0.0, 4.5, 0.3)}
check(m["num_bs"] == 6 and m["bs_file"] == dep, "metrics.json: 6 BSs from %s" % m["bs_file"])
got = {b["id"]: tuple(b["p"]) for b in prob["base_stations"]}
check(got == expected, "the estimator's stations are the file's: %s" % got)
rows = [l.strip().split(",") for l in open(os.path.join(run, "problem", "ranges.csv"))][1:]
ids = sorted({int(r[1]) for r in rows})
check(ids == [1, 2, 3, 4, 5, 6], "ranges to every station of the file (ids %s)" % ids)
# 20 s at 5 Hz TOA epochs, every other 10 Hz node: 100 epochs x 6 BSs (refined mode detects every peak here).
check(len(rows) == 600, "600 ranges in 20 s (got %d)" % len(rows))
# The TOA layer measured distances to the file's positions: at node 0 (the ground-truth start) every range is
# within 0.1 m of the distance to the file's station. Refined-mode mmMAGIC errors are ~1 cm (docs/radio.md), while
# the paper's stations are 5-40 m away from these, so a layer that ignored the file would miss by metres.
p0 = prob["initial"]["p"]
for r in rows:
    if int(r[0]) == 0:
        d = math.dist(p0, expected[int(r[1])])
        check(abs(float(r[2]) - d) < 0.1, "node 0, BS%s: range %.3f m vs distance %.3f m" % (r[1], float(r[2]), d))
# Bound: this run gives ATE 0.013 m smoothed, 0.017 m online (seed 1); the paper-layout run with the same scenario
# and mode gives 0.017 m over the whole flight (docs/results/paper_v1_01.md). 0.10 m (online 0.20 m) is ~8x the observed value, so
# seed-level and numeric variation pass, while a wrong geometry or lost ranges (IMU alone drifts by metres in 20 s)
# fail.
check(m["num_nodes"] == 201, "201 nodes in 20 s at 10 Hz (got %d)" % m["num_nodes"])
check(m["ate_smoothed_m"] is not None and m["ate_smoothed_m"] < 0.10, "smoothed ATE %.4f m < 0.10 m" % m["ate_smoothed_m"])
check(m["ate_online_m"] is not None and m["ate_online_m"] < 0.20, "online ATE %.4f m < 0.20 m" % m["ate_online_m"])
for f in ("smoothed_tum.txt", "online_tum.txt", "timing.json"):
    check(os.path.getsize(os.path.join(run, f)) > 0, f + " written")
sys.exit(1 if fails else 0)
PYEOF
# --true-bs-file: ranges from the true stations, the estimator on a perturbed survey of them
# (config/deployments/paper_5bs_perturbed.yaml, 0.549 m RMS off, position_sigma_m 0.3). A station missing from the
# true file is an error naming both files and the id.
pert=$root/config/deployments/paper_5bs_perturbed.yaml
truef=$root/config/base_stations.yaml
printf 'base_stations:\n  - {id: 1, position_m: [-10, -7, 2], prs_id: 1, comb_offset: 0}\n' >"$tmp/one.yaml"
if "$bin" --bs-file "$pert" --true-bs-file "$tmp/one.yaml" --duration 1 --out "$tmp/bad" 2>"$tmp/err"; then
  fail "--true-bs-file without station 2 accepted"
fi
grep -q -- "--true-bs-file $tmp/one.yaml: no station with id 2 (a station of $pert)" "$tmp/err" ||
  fail "missing true station not explained: $(cat "$tmp/err")"
"$bin" --data "$data" --bs-file "$pert" --true-bs-file "$truef" --duration 20 --range-sigma 0.001 --seed 1 \
  --out "$tmp/cal" --quiet
/usr/bin/python3 - "$tmp/cal" <<'PYEOF'
import json, math, os, sys
run = sys.argv[1]
fails = []
def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        fails.append(what)
m = json.load(open(os.path.join(run, "metrics.json")))
prob = json.load(open(os.path.join(run, "problem", "problem.json")))
true = {1: (-10.0, -7.0, 2.0), 2: (7.0, 13.0, 3.0), 3: (25.0, -35.0, 4.0), 4: (-6.0, 9.0, 5.0), 5: (-4.0, -14.0, 6.0)}
dep = {b["id"]: tuple(b["p"]) for b in prob["base_stations"]}
check(all(math.dist(dep[i], true[i]) > 0.2 for i in true), "the estimator gets the perturbed positions: %s" % dep)
# Range noise 1 mm: at node 0 each range is the distance to the true station (within 1 cm), not to the deployed one
# (0.3-0.8 m away, so a range from it would be off by decimetres for some station).
rows = [l.strip().split(",") for l in open(os.path.join(run, "problem", "ranges.csv"))][1:]
p0 = prob["initial"]["p"]
node0 = [r for r in rows if int(r[0]) == 0]
check(len(node0) == 5, "5 ranges at node 0 (got %d)" % len(node0))
check(all(abs(float(r[2]) - math.dist(p0, true[int(r[1])])) < 0.01 for r in node0), "node 0 ranges from the true stations")
check(max(abs(float(r[2]) - math.dist(p0, dep[int(r[1])])) for r in node0) > 0.1, "... not from the deployed ones")
est = m["bs_position_estimates"]
for i, p in true.items():
    e = est[str(i)]
    check(e["true_m"] == list(p), "BS%d true_m %s" % (i, e["true_m"]))
    check(all(abs(a - b - c) < 1e-9 for a, b, c in zip(e["position_m"], p, e["error_m"])), "BS%d error_m = position_m - true_m" % i)
rms = m["bs_position_rms_error_m"]
want = math.sqrt(sum(math.dist(dep[i], true[i]) ** 2 for i in true) / 5)
check(abs(rms["deployed"] - want) < 1e-9, "deployed RMS error %.4f m (%.4f)" % (rms["deployed"], want))
# The estimate moves towards the truth (on the whole flight and the test's analytic flight it is 1.5x closer).
check(rms["estimated"] < rms["deployed"], "estimated RMS error %.4f m < deployed" % rms["estimated"])
sys.exit(1 if fails else 0)
PYEOF
echo "test_offline_run_deployment: PASS"
