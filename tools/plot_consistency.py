#!/usr/bin/python3
"""NEES over time of a consistency folder (tools/consistency.cpp): DIR/consistency.png from DIR/nees_over_time.csv.
Online and smoothed position NEES averaged over seeds per node, with the chi-square 95 % band of that average and
the expected value 3.

Usage: /usr/bin/python3 tools/plot_consistency.py DIR
Needs Debian's python3-matplotlib and python3-numpy.
"""
import csv
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def column(rows, key):
    return np.array([float(r[key]) if r[key] != "" else np.nan for r in rows])


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    d = sys.argv[1]
    with open(os.path.join(d, "nees_over_time.csv")) as f:
        rows = list(csv.DictReader(f))
    with open(os.path.join(d, "consistency.json")) as f:
        pooled = json.load(f)["pooled"]
    t = column(rows, "t_s")
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.fill_between(t, column(rows, "chi2_lo"), column(rows, "chi2_hi"), color="0.85",
                    label="chi-square 95 %% band of the mean over %d seeds" % pooled["seeds"])
    ax.axhline(3.0, color="0.4", lw=1, ls="--", label="expected (3)")
    ax.plot(t, column(rows, "nees_online"), color="#d95f02", lw=1,
            label="online (newest node), mean %.2f" % pooled["nees_online"])
    ax.plot(t, column(rows, "nees_smoothed"), color="#1b9e77", lw=1.2,
            label="smoothed, mean %.2f" % pooled["nees_smoothed"])
    ax.set_xlabel("time since the first node [s]")
    ax.set_ylabel("position NEES, mean over seeds")
    ax.set_yscale("log")
    ax.set_title("Position NEES: ATE %.3f m, sqrt(PCRB) %.3f m" % (pooled["ate_smoothed_m"], pooled["sqrt_pcrb_m"]))
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(d, "consistency.png"), dpi=110)


if __name__ == "__main__":
    main()
