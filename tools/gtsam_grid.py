#!/usr/bin/env python3
"""Run the GTSAM iSAM2 reference over a grid of base-station counts x range sigmas on EuRoC V1_01.

For each (K, sigma) it makes a problem with tools/make_test_problem.py and solves it with tools/gtsam_isam2.py for
each factorisation, one process at a time, then prints a Markdown summary (smoothed ATE, per-axis RMSE, online ATE,
per-update timing, failures) and writes it, with every run's timing.json, under --work.

Usage: gtsam_grid.py --work DIR [--num-bs 2 3 4 5] [--sigma 0.70 0.35 0.18] [--factorization QR CHOLESKY]
                     [--seed 1] [--duration S] [--integration-sigma X] [--euroc DIR]
"""
import argparse
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", required=True, help="folder for problems, results and summary.md")
    ap.add_argument("--num-bs", type=int, nargs="+", default=[2, 3, 4, 5])
    ap.add_argument("--sigma", type=float, nargs="+", default=[0.70, 0.35, 0.18])
    ap.add_argument("--factorization", nargs="+", default=["QR", "CHOLESKY"])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--integration-sigma", type=float, default=None,
                    help="IMU integration sigma of the problems (default: make_test_problem.py's 1e-4)")
    ap.add_argument("--euroc", default=None, help="EuRoC folder (default: make_test_problem.py's)")
    a = ap.parse_args(argv)

    py = sys.executable
    rows = []
    for k in a.num_bs:
        for s in a.sigma:
            prob = os.path.join(a.work, "problem_bs%d_s%.2f" % (k, s))
            cmd = [py, os.path.join(HERE, "make_test_problem.py"), "--out", prob, "--num-bs", str(k),
                   "--sigma", str(s), "--seed", str(a.seed)]
            if a.duration is not None:
                cmd += ["--duration", str(a.duration)]
            if a.euroc:
                cmd += ["--euroc", a.euroc]
            if a.integration_sigma is not None:
                cmd += ["--integration-sigma", str(a.integration_sigma)]
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            gt = os.path.join(json.load(open(os.path.join(prob, "problem.json")))["source"]["euroc"],
                              "groundtruth_ns.csv")
            for fac in a.factorization:
                out = os.path.join(a.work, "result_bs%d_s%.2f_%s" % (k, s, fac.lower()))
                r = subprocess.run([py, os.path.join(HERE, "gtsam_isam2.py"), prob, "--out", out,
                                    "--factorization", fac, "--gt", gt, "--quiet"])
                if r.returncode not in (0, 3):
                    sys.exit("gtsam_grid: gtsam_isam2.py failed (%d) for %s" % (r.returncode, out))
                t = json.load(open(os.path.join(out, "timing.json")))
                rows.append((k, s, fac, t))
                print("K=%d sigma=%.2f %-8s %s" % (k, s, fac, (
                    "FAILED at node %s" % t["failed_at_node"]) if t["failed"] else
                    "ATE %.3f m, online %.3f m, median %.2f ms" % (t["ate_m"], t["ate_online_m"], t["median_ms"])),
                    flush=True)

    lines = ["| BSs | sigma (m) | factorisation | ATE (m) | E_x | E_y | E_z | online ATE (m) | mean ms | median ms "
             "| p95 ms | max ms | total s | note |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for k, s, fac, t in rows:
        if t["failed"]:
            note = "threw at node %d: %s" % (t["failed_at_node"], (t["failure"] or "").split("\n")[0][:60])
        else:
            note = ""
        f3 = lambda x: "-" if x is None else "%.3f" % x  # noqa: E731
        f2 = lambda x: "-" if x is None else "%.2f" % x  # noqa: E731
        xyz = t.get("rmse_xyz_m") or [None] * 3
        if t["failed"]:
            ate = ["-"] * 5
        else:
            ate = [f3(t["ate_m"])] + [f3(x) for x in xyz] + [f3(t["ate_online_m"])]
        note = ("%d/%d updates" % (t["num_updates"], t["num_nodes"]) + ("; " + note if note else ""))
        lines.append("| %d | %.2f | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            k, s, fac, " | ".join(ate), f2(t["mean_ms"]), f2(t["median_ms"]), f2(t["p95_ms"]), f2(t["max_ms"]),
            f2(t["total_s"]), note))
    summary = "\n".join(lines) + "\n"
    with open(os.path.join(a.work, "summary.md"), "w") as f:
        f.write(summary)
    print(summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
