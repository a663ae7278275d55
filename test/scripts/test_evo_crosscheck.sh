#!/usr/bin/env bash
# Cross-check scripts/evaluate against evo 1.38.1 (the project's venv, $TIL_ROOT/.venv from scripts/install_deps):
# APE unaligned and with -a (Umeyama, no scale), APE rotation angle, RPE over consecutive poses (-d 1 -u f) in
# translation and angle, on a synthetic ground truth and a perturbed 10 Hz copy of it. Agreement to 1e-6.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
venv=$root/.venv
build=${TIL_BUILD_DIR:-$root/build}
tools=$build/devel/lib/toa_imu_localization
if [ ! -x "$venv/bin/evo_ape" ] || [ ! -x "$venv/bin/python" ]; then
  echo "test_evo_crosscheck: FAIL: no evo in $venv (create it with scripts/install_deps)" >&2
  exit 1
fi
for t in make_synthetic evaluate; do
  [ -x "$tools/$t" ] || { echo "test_evo_crosscheck: FAIL: $tools/$t not built" >&2; exit 1; }
done
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export HOME=$tmp/home MPLBACKEND=Agg  # evo keeps its settings under $HOME/.evo: do not touch the user's
mkdir -p "$HOME"

"$tools/make_synthetic" --out "$tmp/flight" --duration 30 --seed 4 --no-noise >/dev/null
gt=$tmp/flight/groundtruth_tum.txt
est=$tmp/est.txt
# Perturbed copy: every 20th pose (10 Hz, like the estimator's nodes), a constant offset plus a position random walk,
# and small random rotations with a slow yaw drift. Quaternions normalised before printing with 9 decimals.
"$venv/bin/python" - "$gt" "$est" <<'PY'
import sys
import numpy as np
rng = np.random.default_rng(42)
d = np.loadtxt(sys.argv[1])[::20]
n = len(d)
d[:, 1:4] += np.array([0.10, -0.20, 0.05]) + np.cumsum(rng.normal(0.0, 0.01, (n, 3)), axis=0)
def qmul(a, b):  # x y z w
    ax, ay, az, aw = a.T; bx, by, bz, bw = b.T
    return np.stack([aw*bx + ax*bw + ay*bz - az*by, aw*by - ax*bz + ay*bw + az*bx,
                     aw*bz + ax*by - ay*bx + az*bw, aw*bw - ax*bx - ay*by - az*bz], axis=1)
rv = rng.normal(0.0, 0.01, (n, 3))
rv[:, 2] += np.linspace(0.0, 0.1, n)  # yaw drift up to 0.1 rad
ang = np.linalg.norm(rv, axis=1, keepdims=True)
dq = np.hstack([rv / ang * np.sin(ang / 2), np.cos(ang / 2)])
q = qmul(d[:, 4:8], dq)
d[:, 4:8] = q / np.linalg.norm(q, axis=1, keepdims=True)
np.savetxt(sys.argv[2], d, fmt="%.9f", header="timestamp tx ty tz qx qy qz qw")
PY

evo() { "$venv/bin/$1" "${@:2}" --no_warnings >/dev/null; }
evo evo_ape tum "$gt" "$est" --save_results "$tmp/ape.zip"
evo evo_ape tum "$gt" "$est" -a --save_results "$tmp/ape_a.zip"
evo evo_ape tum "$gt" "$est" -r angle_deg --save_results "$tmp/ape_rot.zip"
evo evo_rpe tum "$gt" "$est" -d 1 -u f --save_results "$tmp/rpe.zip"
evo evo_rpe tum "$gt" "$est" -d 1 -u f -r angle_deg --save_results "$tmp/rpe_rot.zip"
# Over 1 s: the estimate is at exactly 10 Hz, so "first pose >= 1 s later" is 10 frames, all overlapping pairs.
evo evo_rpe tum "$gt" "$est" -d 10 -u f --all_pairs --save_results "$tmp/rpe1s.zip"
evo evo_rpe tum "$gt" "$est" -d 10 -u f --all_pairs -r angle_deg --save_results "$tmp/rpe1s_rot.zip"

"$tools/evaluate" --gt "$gt" --est "$est" --out "$tmp/ours.json" >/dev/null
"$tools/evaluate" --gt "$gt" --est "$est" --align --out "$tmp/ours_a.json" >/dev/null

"$venv/bin/python" - "$tmp" <<'PY'
import json, sys, zipfile
tmp = sys.argv[1]
def evo(name):
    with zipfile.ZipFile(f"{tmp}/{name}.zip") as z:
        return json.loads(z.read("stats.json"))
ours = json.load(open(f"{tmp}/ours.json"))
ours_a = json.load(open(f"{tmp}/ours_a.json"))
ape, ape_a, ape_rot, rpe, rpe_rot, rpe1s, rpe1s_rot = (
    evo(n) for n in ("ape", "ape_a", "ape_rot", "rpe", "rpe_rot", "rpe1s", "rpe1s_rot"))
checks = [
    ("ATE unaligned", ours["ate_m"], ape["rmse"]),
    ("mean unaligned", ours["mean_m"], ape["mean"]),
    ("median unaligned", ours["median_m"], ape["median"]),
    ("max unaligned", ours["max_m"], ape["max"]),
    ("ATE aligned (-a)", ours_a["ate_m"], ape_a["rmse"]),
    ("max aligned (-a)", ours_a["max_m"], ape_a["max"]),
    ("rotation RMSE deg", ours["rot_rmse_deg"], ape_rot["rmse"]),
    ("RPE consecutive trans", ours["rpe_consecutive"]["trans_m"], rpe["rmse"]),
    ("RPE consecutive rot deg", ours["rpe_consecutive"]["rot_deg"], rpe_rot["rmse"]),
    ("RPE consecutive trans (aligned run)", ours_a["rpe_consecutive"]["trans_m"], rpe["rmse"]),
    ("RPE 1 s trans", ours["rpe_1s"]["trans_m"], rpe1s["rmse"]),
    ("RPE 1 s rot deg", ours["rpe_1s"]["rot_deg"], rpe1s_rot["rmse"]),
]
# 1e-6: both sides read the same 9-decimal text in double precision; the remaining differences are summation order
# and SVD/Log implementations (~1e-12), far below 1e-6 of metres or degrees.
tol = 1e-6
bad = 0
for name, a, b in checks:
    ok = abs(a - b) <= tol
    bad += not ok
    print(f"{'ok  ' if ok else 'FAIL'} {name}: ours {a:.12f} evo {b:.12f} diff {abs(a - b):.2e}")
assert ours["count"] == 301 and ours_a["aligned"] is True, (ours["count"], ours_a["aligned"])
assert ours["rpe_consecutive"]["count"] == 300, ours["rpe_consecutive"]["count"]
sys.exit(1 if bad else 0)
PY
echo "test_evo_crosscheck: evaluate agrees with evo to 1e-6"
