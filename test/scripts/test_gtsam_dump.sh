#!/usr/bin/env bash
# The problem dump (docs/problem_format.md, format 2) with range-bias states, the receiver clock, pseudoranges, TDOA
# and a lever arm, solved by GTSAM (tools/gtsam_isam2.py): both solvers must reach the same MAP estimate of the
# same dumped problem. For each graph below, offline_run (10 s of V1_01, Gaussian ranges, no robust kernel, since
# the format's ranges are Gaussian) dumps its problem; gtsam_isam2.py solves it with iSAM2 (QR) and then
# Gauss-Newton on the whole graph (--batch-refine), which is compared with offline_run's final estimate (its own
# Gauss-Newton refinement of the whole graph). Also: a graph the format cannot describe (an IMU gap) is not
# written, bad problem files are errors that name the file / line, and the CustomFactor Jacobians match central
# differences.
# Needs the project's .venv (gtsam 4.3.0) and the EuRoC V1_01 files ($TIL_EUROC_DIR).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
BIN=${TIL_BUILD_DIR:-$ROOT/build}/devel/lib/toa_imu_localization
PY="$ROOT/.venv/bin/python"
fail() { echo "test_gtsam_dump: FAIL: $*" >&2; exit 1; }
if [ ! -x "$PY" ] || ! "$PY" -c "import gtsam, numpy" 2>/dev/null; then
  fail "no usable Python environment at $ROOT/.venv (gtsam, numpy); run scripts/install_deps to create it"
fi
for t in offline_run evaluate; do [ -x "$BIN/$t" ] || fail "$BIN/$t not built"; done
EUROC=${TIL_EUROC_DIR:-$ROOT/data/euroc_V1_01_easy}
[ -f "$EUROC/imu0.csv" ] || fail "$EUROC/imu0.csv missing (set TIL_EUROC_DIR)"
work=$(mktemp -d "${TMPDIR:-/tmp}/til_gtsam_dump.XXXXXX")
trap 'rm -rf "$work"' EXIT

# The CustomFactor Jacobians of gtsam_isam2.py against central differences on GTSAM's manifolds (retract), at a
# random point with a lever arm. Measured: <= 2.4e-9 (step 1e-6: rounding ~1e-10 per unit of error); a wrong or
# missing term is of order 0.1-1, so 1e-6 separates them.
"$PY" - "$ROOT/tools" <<'PYEOF' || fail "a CustomFactor Jacobian differs from central differences"
import sys, numpy as np
sys.path.insert(0, sys.argv[1])
import gtsam
import gtsam_isam2 as G
from gtsam.symbol_shorthand import X, L, C
rng = np.random.default_rng(3)
v = gtsam.Values()
v.insert(X(0), gtsam.Pose3(gtsam.Rot3.RzRyRx(*rng.normal(size=3)), rng.normal(size=3)))
v.insert(L(1), rng.normal(size=3) * 5); v.insert(L(2), rng.normal(size=3) * 5)
rb1, rb2, rb3 = (gtsam.symbol("r", i) for i in (1, 2, 3))
for k in (rb1, rb2, rb3): v.insert(k, float(rng.normal()))
v.insert(C(0), rng.normal(size=2)); v.insert(C(1), rng.normal(size=2))
lever = np.array([0.1, -0.2, 0.05])
u1, u2 = gtsam.noiseModel.Unit.Create(1), gtsam.noiseModel.Unit.Create(2)
cases = [("range+bias+clock", u1, [X(0), L(1), rb1, C(0)], G.range_error(3.0, lever, True, True)),
         ("range", u1, [X(0), L(1)], G.range_error(3.0, lever, False, False)),
         ("tdoa+bias", u1, [X(0), L(1), L(2), rb1, rb2], G.tdoa_error(0.5, lever, True)),
         # fixed stations (constants, no key): alone, with a bias and the clock, each end of a TDOA, both
         ("range fixed+bias+clock", u1, [X(0), rb1, C(0)], G.range_error(3.0, lever, True, True, rng.normal(size=3) * 5)),
         ("tdoa fixed bs+bias", u1, [X(0), L(2), rb1, rb2], G.tdoa_error(0.5, lever, True, rng.normal(size=3) * 5)),
         ("tdoa fixed ref", u1, [X(0), L(1)], G.tdoa_error(0.5, lever, False, None, rng.normal(size=3) * 5)),
         ("tdoa both fixed+bias", u1, [X(0), rb1, rb2],
          G.tdoa_error(0.5, lever, True, rng.normal(size=3) * 5, rng.normal(size=3) * 5)),
         ("gauss_markov", u1, [rb1, rb2], G.gauss_markov_error(0.8, 0.0)),
         ("clock", u2, [C(0), C(1)], G.clock_error(0.1)),
         ("mean", u1, [rb1, rb2, rb3], G.mean_error(3, 0.0))]
def dim(k):
    return 6 if k == X(0) else (3 if k in (L(1), L(2)) else (2 if k in (C(0), C(1)) else 1))
worst = 0
for name, noise, keys, fn in cases:
    f = gtsam.CustomFactor(noise, gtsam.KeyVector(keys), fn)
    A = f.linearize(v).jacobian()[0]
    cols = []
    for k in keys:
        for i in range(dim(k)):
            d = np.zeros(dim(k)); d[i] = 1e-6
            def err(s):
                vv = gtsam.VectorValues()
                for kk in v.keys():
                    vv.insert(kk, s * d if kk == k else np.zeros(dim(kk)))
                return f.unwhitenedError(v.retract(vv))
            cols.append((err(1) - err(-1)) / 2e-6)
    N = np.array(cols).T
    e = np.abs(A - N).max()
    worst = max(worst, e)
    print(("ok   " if e < 1e-6 else "FAIL ") + "%s CustomFactor Jacobian: max |analytic - numeric| = %.2e" % (name, e))
sys.exit(0 if worst < 1e-6 else 1)
PYEOF

# name | offline_run arguments beyond the common ones
cases=(
  "toa|"
  "constant_mean|--set range_bias_model=constant --set range_bias_mean_sigma_m=0.05"
  "random_walk_lever|--set range_bias_model=random_walk --set lever_arm_body_m=0.1,-0.05,0.08"
  "tdoa_gauss_markov_mean|--measurement-type tdoa --set range_bias_model=gauss_markov --set range_bias_mean_sigma_m=0.05"
  "pseudorange_clock|--measurement-type pseudorange --set clock_model=two_state"
  "toa_fixed|--set fixed_stations=true"
  "tdoa_fixed_random_walk|--measurement-type tdoa --set fixed_stations=true --set range_bias_model=random_walk"
)
for c in "${cases[@]}"; do
  name=${c%%|*}; args=${c#*|}
  # shellcheck disable=SC2086
  "$BIN/offline_run" --data "$EUROC" --duration 10 --seed 1 --set range_robust_kernel=none $args \
    --out "$work/$name" --quiet
  [ -f "$work/$name/problem/problem.json" ] || fail "$name: no problem.json ($(cat "$work/$name/problem/NOT_WRITTEN.txt" 2>/dev/null))"
  "$PY" "$ROOT/tools/gtsam_isam2.py" "$work/$name/problem" --out "$work/$name/gtsam" --factorization QR \
    --batch-refine --quiet
  "$BIN/evaluate" --gt "$work/$name/smoothed_tum.txt" --est "$work/$name/gtsam/estimate_batch_tum.txt" \
    >"$work/$name/diff.json"
done

# Not describable: an IMU gap longer than max_imu_gap_s (pieces integrated with the gap densities).
"$BIN/offline_run" --data "$EUROC" --duration 10 --seed 1 --fault imu_gap=5:0.5 --out "$work/gap" --quiet || true
[ -f "$work/gap/problem/NOT_WRITTEN.txt" ] && [ ! -f "$work/gap/problem/problem.json" ] ||
  fail "a run with an IMU gap wrote a problem (or no NOT_WRITTEN.txt)"
grep -q "gap" "$work/gap/problem/NOT_WRITTEN.txt" || fail "NOT_WRITTEN.txt does not say why"

# Bad problem files: a newer format, an unknown measurement type.
cp -r "$work/toa/problem" "$work/bad_version"
sed -i 's/"format_version": 2/"format_version": 3/' "$work/bad_version/problem.json"
if "$PY" "$ROOT/tools/gtsam_isam2.py" "$work/bad_version" --out "$work/bad_out" --quiet 2>"$work/err"; then
  fail "format_version 3 accepted"
fi
grep -q "bad_version/problem.json: format_version 3 is newer" "$work/err" || fail "newer format not explained: $(cat "$work/err")"
cp -r "$work/toa/problem" "$work/bad_type"
sed -i '3s/,toa,0$/,laser,0/' "$work/bad_type/ranges.csv"
if "$PY" "$ROOT/tools/gtsam_isam2.py" "$work/bad_type" --out "$work/bad_out" --quiet 2>"$work/err"; then
  fail "measurement type 'laser' accepted"
fi
grep -q "bad_type/ranges.csv:3: type 'laser'" "$work/err" || fail "bad type not named: $(cat "$work/err")"
cp -r "$work/toa/problem" "$work/bad_node"
sed -i '2s/^0,/999,/' "$work/bad_node/ranges.csv"
if "$PY" "$ROOT/tools/gtsam_isam2.py" "$work/bad_node" --out "$work/bad_out" --quiet 2>"$work/err"; then
  fail "a range at node 999 of 101 accepted"
fi
grep -q "bad_node/ranges.csv:2: node 999 is not in nodes.csv" "$work/err" || fail "bad node not named: $(cat "$work/err")"

/usr/bin/python3 - "$work" <<'PYEOF'
import csv, json, os, sys
work = sys.argv[1]
fails = []
def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        fails.append(what)

# Tolerances. Measured (10 s, seed 1): the two MAP estimates differ by 0.31-0.36 mm RMS in position on every graph
# here, the plain TOA graph (native GTSAM factors only) included, and the range biases by <= 1.6e-4 m: what the two
# libraries' IMU preintegration and convergence leave. 2 mm (about 5x) and 1 mm leave room for numeric drift across
# GTSAM / compiler versions. A wrong model in problem.json (GTSAM solving it, compared with ours) gives: the lever
# arm's sign flipped 167 mm, the random walk 10x 217 mm, the Gauss-Markov tau 10x 289 mm, the TDOA graph without its
# bias states 455 mm, the constant biases without their mean constraint 3.8 mm (biases 2.0e-3 m), the clock PSDs
# 1e-4x 24 mm. Not caught: the clock PSDs 100x (0.46 mm): five pseudoranges per 0.2 s pin the clock down, so its
# process noise hardly matters here (docs/gtsam_reference.md, "Same estimate").
POS_TOL_M, BIAS_TOL_M = 2e-3, 1e-3
expect = {  # name -> factor kinds GTSAM must have built, with the ranges.csv type they come from
    "toa": {"RangeFactor3D": "toa"},
    "constant_mean": {"RangeFactorWithTransformBias3D": "toa", "PriorFactorDouble": None,
                      "bias_mean(CustomFactor)": None},
    "random_walk_lever": {"RangeFactorWithTransformBias3D": "toa", "BetweenFactorDouble": None},
    "tdoa_gauss_markov_mean": {"tdoa(CustomFactor)": "tdoa", "gauss_markov(CustomFactor)": None,
                               "bias_mean(CustomFactor)": None},
    "pseudorange_clock": {"pseudorange(CustomFactor)": "pseudorange", "clock(CustomFactor)": None},
    # fixed_stations: no station variable, so no station prior, and the ranges are CustomFactors
    "toa_fixed": {"range(CustomFactor)": "toa"},
    "tdoa_fixed_random_walk": {"tdoa(CustomFactor)": "tdoa", "BetweenFactorDouble": None},
}
no_station = ("toa_fixed", "tdoa_fixed_random_walk")
for name, kinds in expect.items():
    d = os.path.join(work, name)
    print("-- " + name)
    prob = json.load(open(os.path.join(d, "problem", "problem.json")))
    check(prob.get("format_version") == 2, "problem.json format_version 2")
    rows = list(csv.DictReader(open(os.path.join(d, "problem", "ranges.csv"))))
    t = json.load(open(os.path.join(d, "gtsam", "timing.json")))
    m = json.load(open(os.path.join(d, "metrics.json")))
    check(not t["failed"] and t["num_updates"] == t["num_nodes"] == m["num_nodes"] > 90,
          "iSAM2 ran every node (%d of %d; ours %d)" % (t["num_updates"], t["num_nodes"], m["num_nodes"]))
    for kind, typ in kinds.items():
        n = t["factors"].get(kind, 0)
        if typ:
            want = sum(r["type"] == typ for r in rows)
            check(n == want and n > 0, "%d %s factors for %d %s rows" % (n, kind, want, typ))
        else:
            check(n > 0, "%d %s factors" % (n, kind))
    if name in no_station:
        check(all(st.get("fixed") for st in prob["base_stations"]) and t["factors"].get("PriorFactorPoint3", 0) == 0,
              "every station fixed in problem.json, no station prior in GTSAM's graph")
    else:
        check(not any(st.get("fixed") for st in prob["base_stations"]) and t["factors"].get("PriorFactorPoint3", 0) > 0,
              "every station a variable with a prior")
    b = t["batch_refine"]
    check(b is not None and b["error_after"] <= b["error_before"], "batch refinement ran and lowered the error")
    diff = json.load(open(os.path.join(d, "diff.json")))
    check(diff["count"] == m["num_nodes"] and diff["ate_m"] < POS_TOL_M,
          "GTSAM MAP vs ours: %.5f m RMS over %d poses (< %.3f m)" % (diff["ate_m"], diff["count"], POS_TOL_M))
    ours_b = m.get("range_bias_estimates_m") or {}
    if ours_b:
        worst = max(abs(ours_b[k] - b["range_bias_estimates_m"][k]) for k in ours_b)
        check(set(ours_b) == set(b["range_bias_estimates_m"]) and worst < BIAS_TOL_M,
              "range biases at the last node agree: worst %.2e m (< %.0e m)" % (worst, BIAS_TOL_M))
# The pseudoranges carry offline_run's receiver clock (--rx-clock default: 300 m + 0.03 m/s from the first epoch,
# node 0's stamp): the clock offset GTSAM estimates at the last node must be that clock. Measured: 0.14 m off on
# these 10 s (the offset trades against the height in this near-coplanar geometry, docs/measurement_models.md),
# 0.007 m on the whole flight (144.5 s). 0.5 m checks the offset's sign and size (a generator or model without it is
# 300 m off, with its sign flipped 600 m), not the drift (0.3 m over 10 s).
nodes = [float(r["t_s"]) for r in csv.DictReader(open(os.path.join(work, "pseudorange_clock", "problem", "nodes.csv")))]
clock = json.load(open(os.path.join(work, "pseudorange_clock", "gtsam", "timing.json")))["batch_refine"]["clock_final"]
want = 300.0 + 0.03 * (nodes[-1] - nodes[0])
check(clock is not None and abs(clock[0] - want) < 0.5,
      "clock offset at the last node %.4f m, generated %.4f m (|diff| < 0.5 m)" % (clock[0] if clock else float("nan"), want))
sys.exit(1 if fails else 0)
PYEOF
echo "test_gtsam_dump: PASS"
