#!/usr/bin/env python3
"""Run scripts/offline_run over BS counts x Gaussian range sigmas and print a Markdown table of the smoothed ATE
(unaligned), online ATE, per-axis RMSE and update timing. Usage:
  tools/offline_grid.py --out DIR [--data DIR] [--num-bs 2 3 4 5] [--sigma 0.70 0.35 0.18] [--seed 1]
"""
import argparse
import json
import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("--data", default=os.path.join(ROOT, "..", "shared", "data", "euroc_V1_01_easy"))
ap.add_argument("--num-bs", type=int, nargs="+", default=[2, 3, 4, 5])
ap.add_argument("--sigma", type=float, nargs="+", default=[0.70, 0.35, 0.18])
ap.add_argument("--seed", type=int, default=1)
ap.add_argument("--out", required=True)
a = ap.parse_args()
rows = []
for k in a.num_bs:
    for s in a.sigma:
        d = os.path.join(a.out, "bs%d_sigma%.2f" % (k, s))
        subprocess.run([os.path.join(ROOT, "scripts", "offline_run"), "--data", a.data, "--num-bs", str(k),
                        "--range-sigma", str(s), "--seed", str(a.seed), "--out", d, "--quiet"], check=True)
        m = json.load(open(os.path.join(d, "metrics.json")))
        rows.append((k, s, m))
print("| BSs | sigma [m] | ATE smoothed [m] | E_x | E_y | E_z | ATE online [m] | median / max update [ms] | damped updates |")
print("|---|---|---|---|---|---|---|---|---|")
for k, s, m in rows:
    e = m["rmse_xyz_smoothed_m"]
    t = m["timing_ms"]
    print("| %d | %.2f | %.3f | %.3f | %.3f | %.3f | %.3f | %.2f / %.2f | %d |" % (
        k, s, m["ate_smoothed_m"], e[0], e[1], e[2], m["ate_online_m"], t["median"], t["max"], m["updates_damped"]))
