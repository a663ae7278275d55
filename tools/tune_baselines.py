#!/usr/bin/env python3
"""Noise-parameter sweep of the baselines on the synthetic flight (never on V1_01).

For each baseline and each setting of its grid, runs offline_run --estimator NAME on the embedded synthetic flight
(seeds --seeds: each seed is a different flight and range draw) with 5 BSs and mmMAGIC TOA ranges (paper mode), and
records ATE (unaligned), online ATE and the time per update. Writes OUT/tuning.json (every run) and OUT/tuning.md
(one table per estimator, sorted by mean ATE; the first row is the setting the baselines use by default).

Usage: tools/tune_baselines.py --out DIR [--seeds 1,2] [--estimators pf,eskf,multilateration,pf_sir] [--quick]
(pf: the default rao_blackwellized model; pf_sir: the plain bootstrap filter, model=sir.)
"""
import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.environ.get("TIL_BUILD_DIR", os.path.join(ROOT, "build"))
TOOL = os.path.join(BUILD, "devel", "lib", "toa_imu_localization", "offline_run")

GRIDS = {
    # The default model (rao_blackwellized); --estimators pf_sir sweeps the plain bootstrap filter.
    "pf": {"particles": [250, 1000, 2000], "gyro_noise": [0.005, 0.02, 0.05], "acc_noise": [0.1, 0.3, 1.0],
           "range_sigma_scale": [1.0, 2.0, 3.0]},
    "pf_sir": {"model": ["sir"], "particles": [500, 1000, 2000], "gyro_noise": [0.02, 0.05], "acc_noise": [0.1, 0.3],
               "range_sigma_scale": [1.0, 2.0, 3.0]},
    "eskf": {"acc_noise_scale": [1, 3, 10, 30], "gyro_noise_scale": [1, 3, 10], "range_sigma_scale": [1.0, 1.5, 2.0]},
    "multilateration": {"max_condition": [1e3, 1e4, 1e6], "max_chi2_per_dof": [0, 9, 25]},
}
QUICK = {
    "pf": {"particles": [300], "gyro_noise": [0.05], "range_sigma_scale": [2.0]},
    "pf_sir": {"model": ["sir"], "particles": [300], "gyro_noise": [0.05], "range_sigma_scale": [2.0]},
    "eskf": {"acc_noise_scale": [1, 10]},
    "multilateration": {"max_condition": [1e6]},
}


def run(est, settings, seed, out, duration, imu_noise_scale=1.0):
    cmd = [TOOL, "--estimator", est.split("_")[0], "--scenario", "mmmagic_indoor_los", "--mode", "paper", "--num-bs", "5",
           "--seed", str(seed), "--out", out, "--quiet", "--imu-noise-scale", str(imu_noise_scale)]
    if duration:
        cmd += ["--duration", str(duration)]
    for k, v in settings.items():
        cmd += ["--set", "%s=%s" % (k, v)]
    subprocess.run(cmd, check=True, stderr=subprocess.DEVNULL)
    m = json.load(open(os.path.join(out, "metrics.json")))
    return {"ate_m": m["ate_smoothed_m"], "ate_online_m": m["ate_online_m"], "mean_ms": m["timing_ms"]["mean"],
            "p95_ms": m["timing_ms"]["p95"], "cpu_s": m["cpu_s"], "diagnostics": m.get("diagnostics", {})}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--estimators", default="pf,eskf,multilateration")
    ap.add_argument("--duration", type=float, default=0.0, help="seconds of flight (0: all 90 s)")
    ap.add_argument("--quick", action="store_true", help="tiny grids, 20 s of flight (for tests)")
    ap.add_argument("--imu-noise-scales", default="1",
                    help="comma list: each setting also runs on flights whose IMU noise and bias random walks are "
                    "this many times the ADIS16448 densities (a real airframe's vibration); ATE mean over all")
    ap.add_argument("--grid", default="", help='JSON object replacing the grid of every estimator swept, e.g. '
                    '\'{"particles": [1000], "gyro_noise": [0.05, 0.1]}\' (a refinement around a first sweep\'s best)')
    a = ap.parse_args()
    if not os.path.exists(TOOL):
        sys.exit("tune_baselines: %s is missing (build offline_run first)" % TOOL)
    seeds = [int(s) for s in a.seeds.split(",")]
    scales = [float(s) for s in a.imu_noise_scales.split(",")]
    duration = 20.0 if a.quick and not a.duration else a.duration
    os.makedirs(a.out, exist_ok=True)
    results = {}
    md = ["# Baseline tuning sweep", "",
          "Synthetic flight (seeds %s; IMU noise x %s), 5 BSs, mmMAGIC TOA ranges (paper mode)%s; ATE unaligned [m]; "
          "mean over seeds and IMU noise scales (per run: scale-major, seed-minor)."
          % (a.seeds, a.imu_noise_scales, ", %g s" % duration if duration else ", 90 s"), ""]
    for est in a.estimators.split(","):
        grid = json.loads(a.grid) if a.grid else (QUICK if a.quick else GRIDS)[est]
        if est == "pf_sir" and a.grid:
            grid = dict({"model": ["sir"]}, **grid)
        keys = list(grid)
        rows = []
        for values in itertools.product(*[grid[k] for k in keys]):
            settings = dict(zip(keys, values))
            per_seed = []
            for scale in scales:
                for seed in seeds:
                    out = os.path.join(a.out, "runs", est, "_".join("%s%s" % kv for kv in settings.items()),
                                       "seed%d_imu%g" % (seed, scale))
                    per_seed.append(run(est, settings, seed, out, duration, scale))
            ates = [r["ate_m"] for r in per_seed if r["ate_m"] is not None]
            row = {"settings": settings, "runs": per_seed,
                   "ate_mean_m": statistics.mean(ates) if ates else None,
                   "ate_online_mean_m": statistics.mean([r["ate_online_m"] for r in per_seed if r["ate_online_m"] is not None] or [float("nan")]),
                   "mean_ms": statistics.mean(r["mean_ms"] for r in per_seed),
                   "p95_ms": max(r["p95_ms"] for r in per_seed),
                   "cpu_s": statistics.mean(r["cpu_s"] for r in per_seed)}
            rows.append(row)
            print("%-16s %-70s ATE %s  %.3f ms/update" % (est, settings, "%.3f" % row["ate_mean_m"] if ates else "n/a",
                                                          row["mean_ms"]), flush=True)
        rows.sort(key=lambda r: float("inf") if r["ate_mean_m"] is None else r["ate_mean_m"])
        results[est] = rows
        md += ["## %s" % est, "", "| " + " | ".join(keys) + " | ATE mean [m] | per seed | online ATE [m] | "
               "update mean [ms] | p95 [ms] | CPU per run [s] |", "|" + "---|" * (len(keys) + 6)]
        for r in rows:
            md.append("| " + " | ".join(str(r["settings"][k]) for k in keys) + " | %s | %s | %.3f | %.3f | %.3f | %.2f |" % (
                "%.3f" % r["ate_mean_m"] if r["ate_mean_m"] is not None else "n/a",
                " / ".join("%.3f" % x["ate_m"] if x["ate_m"] is not None else "n/a" for x in r["runs"]),
                r["ate_online_mean_m"], r["mean_ms"], r["p95_ms"], r["cpu_s"]))
        md.append("")
        print("best %s: %s, ATE %s" % (est, rows[0]["settings"], rows[0]["ate_mean_m"]), flush=True)
    json.dump({"seeds": seeds, "imu_noise_scales": scales, "duration_s": duration, "results": results}, open(os.path.join(a.out, "tuning.json"), "w"),
              indent=1)
    open(os.path.join(a.out, "tuning.md"), "w").write("\n".join(md) + "\n")
    print("written: %s, %s" % (os.path.join(a.out, "tuning.json"), os.path.join(a.out, "tuning.md")))


if __name__ == "__main__":
    main()
