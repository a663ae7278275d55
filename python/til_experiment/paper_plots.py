"""Figures of a paper-suite results folder into RESULTS_DIR/figures/:
  fig3_boxplot.png      translation error per scenario and BS count, both TOA modes (the paper's Fig. 3)
  fig4_trajectory.png   3D trajectory coloured by position error, with attitude arrows (the paper's Fig. 4)
  fig2_correlation.png  PRS correlation profile with threshold, detected and true peaks (the paper's Fig. 2), from
                        the profile CSVs of `toa_generate --dump-profile` (RESULTS_DIR/profiles/*.csv)
  error_over_time.png   signed position error per axis over time
  error_cdf.png         CDF of the horizontal and vertical error (TR 38.857's metric), largest BS count

Command line: scripts/experiment --suite plots RESULTS_DIR [--traj SCENARIO] (the paper suite calls write_figures).
Needs matplotlib and numpy.
"""
import csv
import glob
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .common import ExperimentError  # noqa: E402

SCENARIOS = ["quadriga_industrial_los", "3gpp_38901_indoor_los", "mmmagic_indoor_los"]
LABEL = {"quadriga_industrial_los": "QuaDRiGa-Industrial-LOS", "3gpp_38901_indoor_los": "3GPP-38.901-Indoor-LOS",
         "mmmagic_indoor_los": "mmMAGIC-Indoor-LOS"}
MODE_COLOUR = {"paper": "#d95f02", "refined": "#1b9e77"}
DPI = 110


def fail(msg):
    raise ExperimentError(msg)


def read_errors(path):
    """errors.csv -> {(scenario, mode, num_bs): {"t": [], "e": [], "xyz": [], "seed": []}}"""
    if not os.path.isfile(path):
        fail(f"{path} does not exist (run scripts/experiment first)")
    out = {}
    with open(path, newline="") as fh:
        r = csv.reader(fh)
        header = next(r, None)
        if header is None or header[:5] != ["scenario", "mode", "num_bs", "seed", "t_s"]:
            fail(f"{path}: unexpected header {header}")
        for line_no, row in enumerate(r, start=2):
            try:
                key = (row[0], row[1], int(row[2]))
                d = out.setdefault(key, {"t": [], "e": [], "xyz": [], "seed": []})
                d["seed"].append(int(row[3]))
                d["t"].append(float(row[4]))
                d["xyz"].append((float(row[5]), float(row[6]), float(row[7])))
                d["e"].append(float(row[8]))
            except (ValueError, IndexError):
                fail(f"{path}:{line_no}: malformed line")
    if not out:
        fail(f"{path} holds no errors")
    return out


def read_records(results):
    """results.json -> (first seed, {(scenario, mode, num_bs, seed): the "smoothed" evaluation record}): the numbers
    the figures print come from the C++ evaluation, not from a computation of their own."""
    path = os.path.join(results, "results.json")
    try:
        with open(path) as f:
            d = json.load(f)
        recs = {(r["scenario"], r["mode"], r["num_bs"], r["seed"]): r["smoothed"] for r in d["records"] if r["ok"]}
        return d["first_seed"], recs
    except (OSError, ValueError, KeyError, TypeError) as e:
        fail(f"cannot read the records of {path}: {e}")


def save(fig, path):
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    print(f"experiment: wrote {path} ({os.path.getsize(path) // 1024} kB)")


def fig3_boxplot(errors, out):
    scen = [s for s in SCENARIOS if any(k[0] == s for k in errors)]
    modes = [m for m in ("paper", "refined") if any(k[1] == m for k in errors)]
    bss = sorted({k[2] for k in errors})
    fig, axes = plt.subplots(1, len(scen), figsize=(4.2 * len(scen), 4.0), sharey=True, squeeze=False)
    w = 0.8 / len(modes)
    for ax, s in zip(axes[0], scen):
        for mi, m in enumerate(modes):
            data, pos = [], []
            for bi, k in enumerate(bss):
                if (s, m, k) in errors:
                    data.append(np.maximum(np.asarray(errors[(s, m, k)]["e"]), 1e-4))
                    pos.append(bi + (mi - (len(modes) - 1) / 2) * w)
            if not data:
                continue
            bp = ax.boxplot(data, positions=pos, widths=w * 0.9, whis=(5, 95), showfliers=False, patch_artist=True,
                            medianprops={"color": "k"})
            for b in bp["boxes"]:
                b.set_facecolor(MODE_COLOUR[m])
                b.set_alpha(0.75)
            ax.plot([], [], "s", color=MODE_COLOUR[m], label=f"{m} TOA mode")
        ax.set_xticks(range(len(bss)))
        ax.set_xticklabels([str(k) for k in bss])
        ax.set_xlabel("number of BSs")
        ax.set_yscale("log")
        ax.set_title(LABEL.get(s, s), fontsize=10)
        ax.grid(True, which="both", axis="y", alpha=0.3)
    axes[0][0].set_ylabel("translation error [m] (box 25-75 %, whiskers 5-95 %)")
    axes[0][-1].legend(loc="upper right", fontsize=8)
    fig.suptitle("Translation error of the smoothed trajectory, all nodes and seeds", fontsize=11)
    fig.tight_layout()
    save(fig, os.path.join(out, "fig3_boxplot.png"))


def read_traj(path):
    d = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if d.shape[0] < 2 or d.shape[1] != 15:
        fail(f"{path}: expected 15 columns and at least 2 rows")
    return d


def body_axes(q):
    """Body x, y, z axes in the world (three n x 3 arrays) from quaternions (w, x, y, z), one per row."""
    w, x, y, z = q.T
    ax = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], axis=1)
    ay = np.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], axis=1)
    az = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)
    return ax, ay, az


def fig4_trajectory(results, scenario, out, records):
    panels = []
    for m in ("paper", "refined"):
        cands = sorted(glob.glob(os.path.join(results, "trajectories", f"{scenario}_{m}_*bs.csv")))
        if cands:
            panels.append((m, cands[-1]))  # the most BSs
    if not panels:
        cands = sorted(glob.glob(os.path.join(results, "trajectories", "*.csv")))
        if not cands:
            fail(f"no trajectories in {results}/trajectories")
        panels = [("", cands[-1])]
    data = [(m, p, read_traj(p)) for m, p in panels]
    emax = max(np.percentile(np.linalg.norm(d[:, 1:4] - d[:, 8:11], axis=1), 98) for _, _, d in data)
    fig = plt.figure(figsize=(5.6 * len(data), 5.0))
    for i, (m, p, d) in enumerate(data):
        ax = fig.add_subplot(1, len(data), i + 1, projection="3d")
        e = np.linalg.norm(d[:, 1:4] - d[:, 8:11], axis=1)
        ax.plot(d[:, 8], d[:, 9], d[:, 10], color="0.55", lw=0.8, label="ground truth")
        sc = ax.scatter(d[:, 1], d[:, 2], d[:, 3], c=e, cmap="viridis", vmin=0, vmax=emax, s=4, label="estimate")
        step = max(1, len(d) // 40)
        sel = slice(0, None, step)
        # Attitude as the body axes (EuRoC's IMU frame: x points up when hovering, z forward).
        for axis, colour, lab in zip(body_axes(d[sel, 4:8]), ("crimson", "forestgreen", "royalblue"),
                                     ("body x", "body y", "body z")):
            ax.quiver(d[sel, 1], d[sel, 2], d[sel, 3], axis[:, 0], axis[:, 1], axis[:, 2], length=0.18,
                      color=colour, lw=0.7, label=f"{lab} axis (estimate)")
        span = np.ptp(d[:, 8:11], axis=0)
        ax.set_box_aspect(np.maximum(span, 0.3 * span.max()))
        name = os.path.basename(p)[:-4]  # SCENARIO_MODE_Kbs (the first seed's run)
        scen, mode, k = name.rsplit("_", 2)
        rec = records[1].get((scen, mode, int(k[:-2]), records[0]))
        ax.set_title(f"{name}\nATE {rec['ate_m']:.3f} m" if rec else name, fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        if i == 0:
            ax.legend(loc="upper left", fontsize=7)
        fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.1, label="position error [m]")
    fig.tight_layout()
    save(fig, os.path.join(out, "fig4_trajectory.png"))


def read_profile(path):
    meta = {}
    with open(path) as fh:
        first = fh.readline()
    for tok in first.lstrip("#").split():
        if "=" in tok:
            k, v = tok.split("=", 1)
            try:
                meta[k] = float(v)
            except ValueError:
                meta[k] = v
    d = np.loadtxt(path, delimiter=",", skiprows=2, ndmin=2)
    if d.shape[1] != 5 or d.shape[0] < 4:
        fail(f"{path}: expected the 5-column profile of toa_generate --dump-profile")
    return meta, d


def fig2_correlation(results, out):
    files = sorted(glob.glob(os.path.join(results, "profiles", "*.csv")))
    if not files:
        print("experiment: no profiles/*.csv: skipping fig2_correlation.png", file=sys.stderr)
        return
    profs = [(os.path.basename(f)[:-4], *read_profile(f)) for f in files]
    name0, meta0, d0 = profs[0]
    fig, (ax, axz) = plt.subplots(1, 2, figsize=(11, 4.0), gridspec_kw={"width_ratios": [1.6, 1]})
    true_m = d0[0, 4]
    for a in (ax, axz):
        a.plot(d0[:, 0], d0[:, 1], "-o", ms=2.5, lw=1, color="C0", label="|correlation|")
        a.axhline(d0[0, 2], color="C3", ls="--", lw=1, label="detection threshold")
        a.axvline(true_m, color="k", lw=1.2, label=f"true range {true_m:.3f} m")
        for i, (name, meta, d) in enumerate(profs):
            mode = name.split("_")[-1]
            a.axvline(d[0, 3], color=MODE_COLOUR.get(mode, f"C{i + 4}"), ls=":", lw=1.8,
                      label=f"detected, {mode} mode: {d[0, 3]:.3f} m")
        a.grid(alpha=0.3)
        a.set_xlabel("delay x c [m]")
    ax.set_ylabel("normalised correlation magnitude")
    ax.set_title(f"PRS correlation profile, {name0.rsplit('_', 1)[0]}, BS{int(meta0.get('bs_id', 1))}", fontsize=10)
    span = 4 * (d0[1, 0] - d0[0, 0])
    axz.set_xlim(true_m - span, true_m + span)
    axz.set_title("zoom around the first peak", fontsize=10)
    axz.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    save(fig, os.path.join(out, "fig2_correlation.png"))


def error_over_time(errors, out, records):
    scen = [s for s in SCENARIOS if any(k[0] == s for k in errors)]
    modes = [m for m in ("paper", "refined") if any(k[1] == m for k in errors)]
    kmax = max(k[2] for k in errors)
    fig, axes = plt.subplots(len(scen), len(modes), figsize=(5.5 * len(modes), 2.4 * len(scen)), sharex=True,
                             squeeze=False)
    for i, s in enumerate(scen):
        for j, m in enumerate(modes):
            ax = axes[i][j]
            d = errors.get((s, m, kmax))
            if d is None:
                ax.set_visible(False)
                continue
            seed0 = min(d["seed"])
            idx = [n for n, sd in enumerate(d["seed"]) if sd == seed0]
            t = np.asarray(d["t"])[idx]
            xyz = np.asarray(d["xyz"])[idx]
            rec = records[1].get((s, m, kmax, seed0))
            for a, c in zip(range(3), ("x", "y", "z")):
                lab = f"{c} (RMSE {rec['rmse_xyz_m'][a]:.3f} m)" if rec else c
                ax.plot(t, xyz[:, a], lw=0.9, label=lab)
            ax.axhline(0, color="k", lw=0.5)
            ax.set_title(f"{LABEL.get(s, s)}, {m} mode, {kmax} BSs, seed {seed0}", fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper right", ncol=3)
            if j == 0:
                ax.set_ylabel("error [m]")
    for ax in axes[-1]:
        ax.set_xlabel("time since start [s]")
    fig.tight_layout()
    save(fig, os.path.join(out, "error_over_time.png"))


def error_cdf(errors, out):
    """figures/error_cdf.png: CDF of the horizontal and the vertical error of the smoothed trajectory (every node of
    every seed), per scenario, for the largest BS count, both TOA modes: the curves behind TR 38.857's 50 / 80 / 90 %
    points."""
    kmax = max(k for (_, _, k) in errors)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, (title, comp) in zip(axes, (("horizontal", lambda x, y, z: (x * x + y * y) ** 0.5),
                                        ("vertical", lambda x, y, z: abs(z)))):
        for si, scen in enumerate(SCENARIOS):
            for mode, style in (("paper", "-"), ("refined", "--")):
                d = errors.get((scen, mode, kmax))
                if not d:
                    continue
                v = np.sort(np.array([comp(*e) for e in d["xyz"]]))
                ax.plot(v, np.arange(1, len(v) + 1) / len(v), style, color=f"C{si}", label=f"{LABEL[scen]}, {mode}")
        for q in (0.5, 0.8, 0.9):
            ax.axhline(q, color="0.6", lw=0.6)
        ax.set_xscale("log")
        ax.set_xlabel(f"{title} error [m] (log)")
        ax.set_title(f"{title} error CDF, {kmax} BSs, all seeds")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("fraction of nodes")
    axes[1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    save(fig, os.path.join(out, "error_cdf.png"))


def write_figures(results_dir, traj="mmmagic_indoor_los"):
    """RESULTS_DIR/figures/*.png from RESULTS_DIR's errors.csv, trajectories/, profiles/ and results.json."""
    if not os.path.isdir(results_dir):
        fail(f"results folder {results_dir} does not exist")
    out = os.path.join(results_dir, "figures")
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        fail(f"cannot create {out}: {e}")
    if not os.access(out, os.W_OK):
        fail(f"{out} is not writable")
    errors = read_errors(os.path.join(results_dir, "errors.csv"))
    fig3_boxplot(errors, out)
    scen = traj if glob.glob(os.path.join(results_dir, "trajectories", f"{traj}_*.csv")) else ""
    if not scen:
        any_traj = sorted(glob.glob(os.path.join(results_dir, "trajectories", "*.csv")))
        scen = os.path.basename(any_traj[0]).split("_paper_")[0].split("_refined_")[0] if any_traj else traj
    records = read_records(results_dir)
    fig4_trajectory(results_dir, scen, out, records)
    fig2_correlation(results_dir, out)
    error_over_time(errors, out, records)
    error_cdf(errors, out)

