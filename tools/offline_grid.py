#!/usr/bin/env python3
"""Run scripts/offline_run over BS counts x Gaussian range sigmas and print a Markdown table of the smoothed ATE
(unaligned), online ATE, per-axis RMSE and update timing. With --gtsam, GTSAM 4.3 iSAM2 also solves each cell's
dumped problem (the very same measurements; Cholesky, or QR where Cholesky throws) and its ATE is added.
Usage:
  tools/offline_grid.py --out DIR [--data DIR] [--num-bs 2 3 4 5] [--sigma 0.70 0.35 0.18] [--seed 1] [--gtsam]
"""
import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from dataset_paths import find_groundtruth  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("--data", default=os.path.join(ROOT, "data", "euroc_V1_01_easy"))
ap.add_argument("--bs-file", default=os.path.join(ROOT, "config", "base_stations.yaml"), help="deployment file (the first K stations are used)")
ap.add_argument("--num-bs", type=int, nargs="+", default=[2, 3, 4, 5])
ap.add_argument("--sigma", type=float, nargs="+", default=[0.70, 0.35, 0.18])
ap.add_argument("--seed", type=int, default=1)
ap.add_argument("--out", required=True)
ap.add_argument("--gtsam", action="store_true", help="also run GTSAM iSAM2 on each cell's problem")
a = ap.parse_args()
rows = []
for k in a.num_bs:
    for s in a.sigma:
        d = os.path.join(a.out, "bs%d_sigma%.2f" % (k, s))
        subprocess.run([os.path.join(ROOT, "scripts", "offline_run"), "--data", a.data, "--bs-file", a.bs_file, "--num-bs", str(k),
                        "--range-sigma", str(s), "--seed", str(a.seed), "--out", d, "--quiet"], check=True)
        m = json.load(open(os.path.join(d, "metrics.json")))
        g = None
        if a.gtsam:
            gt_file = find_groundtruth(a.data)
            for fact in ("CHOLESKY", "QR"):
                gdir = os.path.join(d, "gtsam_" + fact.lower())
                cmd = [os.path.join(ROOT, ".venv", "bin", "python"), os.path.join(ROOT, "tools", "gtsam_isam2.py"),
                       os.path.join(d, "problem"), "--out", gdir, "--factorization", fact, "--quiet"]
                if gt_file:
                    cmd += ["--gt", gt_file]
                subprocess.run(cmd, check=False)
                g = json.load(open(os.path.join(gdir, "timing.json")))
                g["factorization"] = fact
                if not g.get("failed"):
                    break
        rows.append((k, s, m, g))
head = "| BSs | sigma [m] | ATE smoothed [m] | E_x | E_y | E_z | ATE online [m] | median / max update [ms] |"
if a.gtsam:
    head += " GTSAM ATE [m] | GTSAM online [m] | GTSAM median / max [ms] |"
print(head)
print("|" + "---|" * (head.count("|") - 1))
for k, s, m, g in rows:
    e = m["rmse_xyz_smoothed_m"]
    t = m["timing_ms"]
    line = "| %d | %.2f | %.3f | %.3f | %.3f | %.3f | %.3f | %.2f / %.2f |" % (
        k, s, m["ate_smoothed_m"], e[0], e[1], e[2], m["ate_online_m"], t["median"], t["max"])
    if a.gtsam:
        fact = "" if g["factorization"] == "CHOLESKY" else " (QR: Cholesky threw)"
        line += " %.3f%s | %.3f | %.2f / %.2f |" % (g.get("ate_m", float("nan")), fact,
                                                   g.get("ate_online_m", float("nan")), g["median_ms"], g["max_ms"])
    print(line)
