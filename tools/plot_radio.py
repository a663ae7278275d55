#!/usr/bin/python3
"""Figures of a toa_generate --figures DIR run: DIR/room_los.png (top view of the scene: base stations, obstacles
of the environment file and the receiver track coloured by the number of LOS links), DIR/range_error_hist.png
(range-error histograms, LOS vs NLOS links) and DIR/snr_time.png (SNR per resource element over time per BS).
Reads DIR/ranges.csv, DIR/track.csv and DIR/stations.csv written by toa_generate (first seed only), and
DIR/figures.json (the scenario's environment file and name) for what --environment and --title do not give.
scripts/toa_generate --figures DIR runs it after the tool.

Usage: python3 tools/plot_radio.py --dir DIR [--environment FILE.yaml] [--title TEXT]
Needs matplotlib, numpy and PyYAML (the project's .venv, or Debian's python3-matplotlib / python3-yaml).
"""
import argparse
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def obstacles(path):
    if not path:
        return []
    import yaml

    with open(path) as f:
        env = yaml.safe_load(f)
    out = []
    for o in env.get("obstacles", []):
        if "box_min_m" in o:
            lo, hi = o["box_min_m"], o["box_max_m"]
            poly = [[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]
        else:
            poly = o["polygon_m"]
        out.append((o.get("name", ""), np.array(poly, dtype=float)))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dir", required=True)
    ap.add_argument("--environment", default="")
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    meta_path = os.path.join(a.dir, "figures.json")
    meta = {}
    if os.path.exists(meta_path):
        import json

        with open(meta_path) as f:
            meta = json.load(f)
        a.environment = a.environment or meta.get("environment", "")
        a.title = a.title or meta.get("title", "")
    rows = read_csv(meta.get("ranges") or os.path.join(a.dir, "ranges.csv"))
    if not rows:
        sys.exit("plot_radio: no rows in ranges.csv")
    seed = rows[0]["seed"]
    rows = [r for r in rows if r["seed"] == seed]
    track = read_csv(os.path.join(a.dir, "track.csv"))
    stations = read_csv(os.path.join(a.dir, "stations.csv"))

    # 1. Room: top view.
    los_count = {}
    for r in rows:
        los_count.setdefault(r["t_s"], 0)
        los_count[r["t_s"]] += int(r["los"])
    t = [float(x["t_s"]) for x in track]
    xy = np.array([[float(x["x_m"]), float(x["y_m"])] for x in track])
    los_links = np.array([los_count.get("%.6f" % ti, 0) for ti in t])
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    for name, poly in obstacles(a.environment):
        ax.add_patch(Polygon(poly, closed=True, facecolor="0.6", edgecolor="0.2", alpha=0.8))
        c = poly.mean(axis=0)
        ax.text(c[0], c[1], name, fontsize=6, ha="center", va="center")
    nbs = max(len(stations), 1)
    sc = ax.scatter(xy[:, 0], xy[:, 1], c=los_links, s=4, cmap="viridis", vmin=0, vmax=nbs)
    fig.colorbar(sc, ax=ax, label="LOS links at the epoch")
    for s in stations:
        x, y = float(s["x_m"]), float(s["y_m"])
        ax.plot(x, y, "r^", ms=9)
        ax.annotate("BS%s (z %.1f m)" % (s["bs_id"], float(s["z_m"])), (x, y), textcoords="offset points",
                    xytext=(5, 5), fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title((a.title + ": " if a.title else "") + "base stations, obstacles, track by LOS links")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(a.dir, "room_los.png"), dpi=130)
    plt.close(fig)

    # 2. Range-error histograms, LOS vs NLOS.
    err = {"1": [], "0": []}
    for r in rows:
        if r["detected"] == "1":
            err[r["los"]].append(float(r["error_m"]))
    fig, ax = plt.subplots(figsize=(7, 4))
    lo = min([min(v) for v in err.values() if v] + [0.0])
    hi = max([np.percentile(v, 99.5) for v in err.values() if v] + [0.1])
    bins = np.linspace(lo, hi, 80)
    for key, label, col in (("1", "LOS", "tab:blue"), ("0", "NLOS", "tab:red")):
        v = np.array(err[key])
        if len(v):
            ax.hist(v, bins=bins, alpha=0.6, color=col,
                    label="%s: n %d, mean %.3f m, std %.3f m" % (label, len(v), v.mean(), v.std(ddof=1) if len(v) > 1 else 0))
    ax.set_xlabel("range error (measured - true) [m]")
    ax.set_ylabel("count")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    ax.set_title((a.title + ": " if a.title else "") + "range error, LOS vs NLOS links")
    fig.tight_layout()
    fig.savefig(os.path.join(a.dir, "range_error_hist.png"), dpi=130)
    plt.close(fig)

    # 3. SNR over time per BS (link SNR per RE; open markers: not detected).
    fig, ax = plt.subplots(figsize=(8, 4))
    t0 = float(rows[0]["t_s"])
    for s in stations:
        rs = [r for r in rows if r["bs_id"] == s["bs_id"]]
        if not rs:
            continue
        tt = np.array([float(r["t_s"]) - t0 for r in rs])
        snr = np.array([float(r["snr_db"]) for r in rs])
        det = np.array([r["detected"] == "1" for r in rs])
        line, = ax.plot(tt, snr, lw=0.8, label="BS%s" % s["bs_id"])
        if (~det).any():
            ax.plot(tt[~det], snr[~det], "o", mfc="none", color=line.get_color(), ms=3)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("SNR per resource element [dB]")
    ax.set_title((a.title + ": " if a.title else "") + "link SNR per BS (circles: not detected)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=5)
    fig.tight_layout()
    fig.savefig(os.path.join(a.dir, "snr_time.png"), dpi=130)
    plt.close(fig)
    print("plot_radio: wrote room_los.png, range_error_hist.png, snr_time.png in", a.dir)


if __name__ == "__main__":
    main()
