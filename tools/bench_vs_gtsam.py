#!/usr/bin/env python3
"""Benchmark: our incremental smoother against GTSAM 4.3 iSAM2 on exactly the same problem.

Runs scripts/offline_run (which also dumps its problem, docs/problem_format.md), then tools/gtsam_isam2.py on
that dump, and prints and writes both solvers' per-update timing (update + estimate read), final ATE and the
ratios ours / GTSAM into OUT/bench.json. If GTSAM's default Cholesky iSAM2 throws, the QR variant is run and the
report says so.
"""
import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from dataset_paths import find_groundtruth  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=os.path.join(ROOT, "data", "euroc_V1_01_easy"),
                    help="EuRoC ASL folder (default: data/euroc_V1_01_easy)")
    ap.add_argument("--bs-file", default=os.path.join(ROOT, "config", "base_stations.yaml"), help="deployment file (default: config/base_stations.yaml)")
    ap.add_argument("--num-bs", type=int, default=5)
    ap.add_argument("--range-sigma", type=float, default=0.18)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration", type=float, default=0.0, help="seconds of flight (0: all)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    ours_dir = os.path.join(a.out, "ours")
    cmd = [os.path.join(ROOT, "scripts", "offline_run"), "--data", a.data, "--bs-file", a.bs_file, "--num-bs", str(a.num_bs),
           "--range-sigma", str(a.range_sigma), "--seed", str(a.seed), "--out", ours_dir, "--quiet"]
    if a.duration > 0:
        cmd += ["--duration", str(a.duration)]
    subprocess.run(cmd, check=True)
    ours = json.load(open(os.path.join(ours_dir, "metrics.json")))
    # Ground truth for GTSAM's ATE: the same association (nearest within 20 ms) on the dataset's ground truth.
    gt_file = find_groundtruth(a.data)
    py = os.path.join(ROOT, ".venv", "bin", "python")
    if not os.path.exists(py):
        sys.exit("bench_vs_gtsam: the project's Python environment is missing: run scripts/install_deps")
    g = None
    notes = []
    for fact in ("CHOLESKY", "QR"):
        gdir = os.path.join(a.out, "gtsam_" + fact.lower())
        gcmd = [py, os.path.join(ROOT, "tools", "gtsam_isam2.py"), os.path.join(ours_dir, "problem"), "--out", gdir,
                "--factorization", fact, "--quiet"]
        if gt_file:
            gcmd += ["--gt", gt_file]
        subprocess.run(gcmd, check=False)
        g = json.load(open(os.path.join(gdir, "timing.json")))
        if not g.get("failed"):
            break
        notes.append("GTSAM iSAM2 with %s threw at node %s (%s); " % (fact, g.get("failed_at_node"),
                                                                     (g.get("failure") or "")[:120]))
    fact_used = g.get("factorization", "?")
    ours_t = ours["timing_ms"]
    res = {
        "data": a.data, "num_bs": a.num_bs, "range_sigma_m": a.range_sigma, "seed": a.seed,
        "ours": {"median_ms": ours_t["median"], "mean_ms": ours_t["mean"], "p95_ms": ours_t["p95"],
                 "max_ms": ours_t["max"], "total_s": ours["timing_total_s"], "ate_m": ours["ate_smoothed_m"],
                 "ate_online_m": ours["ate_online_m"],
                 "final_refinement_ms": ours.get("final_refinement", {}).get("time_ms")},
        "gtsam": {"factorization": fact_used, "failed": bool(g.get("failed")), "median_ms": g.get("median_ms"),
                  "mean_ms": g.get("mean_ms"), "p95_ms": g.get("p95_ms"), "max_ms": g.get("max_ms"),
                  "total_s": g.get("total_s"), "ate_m": g.get("ate_m"), "ate_online_m": g.get("ate_online_m")},
        "notes": "".join(notes),
    }
    gg = res["gtsam"]
    res["median_ratio"] = ours_t["median"] / gg["median_ms"] if gg["median_ms"] else None
    res["mean_ratio"] = ours_t["mean"] / gg["mean_ms"] if gg["mean_ms"] else None
    res["max_ratio"] = ours_t["max"] / gg["max_ms"] if gg["max_ms"] else None
    res["total_ratio"] = ours["timing_total_s"] / gg["total_s"] if gg["total_s"] else None
    res["ate_ratio"] = ours["ate_smoothed_m"] / gg["ate_m"] if gg.get("ate_m") else None
    res["max_ms"] = {"ours": ours_t["max"], "gtsam": gg["max_ms"]}
    res["total_s"] = {"ours": ours["timing_total_s"], "gtsam": gg["total_s"]}
    res["ate_m"] = {"ours": ours["ate_smoothed_m"], "gtsam": gg.get("ate_m")}
    with open(os.path.join(a.out, "bench.json"), "w") as f:
        json.dump(res, f, indent=2)
    print("bench_vs_gtsam: %s, %d BSs, range sigma %.2f m, seed %d" % (a.data, a.num_bs, a.range_sigma, a.seed))
    print("%-22s %10s %10s %10s %10s %10s %10s" % ("per update (ms)", "median", "mean", "p95", "max", "total s", "ATE m"))
    o = res["ours"]
    print("%-22s %10.3f %10.3f %10.3f %10.3f %10.3f %10.4f" % ("ours", o["median_ms"], o["mean_ms"], o["p95_ms"],
                                                             o["max_ms"], o["total_s"], o["ate_m"]))
    print("%-22s %10.3f %10.3f %10.3f %10.3f %10.3f %10.4f" % ("GTSAM iSAM2 " + fact_used, gg["median_ms"],
                                                             gg["mean_ms"], gg["p95_ms"], gg["max_ms"],
                                                             gg["total_s"], gg.get("ate_m") or float("nan")))
    print("ratios ours/GTSAM: median %.3f, mean %.3f, max %.3f, total %.3f, ATE %.3f" % (
        res["median_ratio"], res["mean_ratio"], res["max_ratio"], res["total_ratio"], res["ate_ratio"] or float("nan")))
    if notes:
        print("note: " + res["notes"])
    print("written: " + os.path.join(a.out, "bench.json"))


if __name__ == "__main__":
    main()
