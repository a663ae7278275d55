#!/usr/bin/env python3
"""Run every estimator on the paper's 12 configurations and tabulate them (docs/baselines.md).

Configurations: 3 scenarios (QuaDRiGa industrial, 3GPP indoor, mmMAGIC indoor) x 2..5 BSs, each in both TOA modes
(paper: integer-sample first peak; refined: sub-sample) and for seeds 1..N. Estimators: graph (ours), pf, eskf,
multilateration, gtsam (iSAM2 on the graph's dumped problem; needs .venv). Each run is scripts/offline_run's binary
with --estimator NAME; total CPU time and peak memory (max RSS) come from wait4() on the run (for gtsam: the GTSAM
Python process alone, from its metrics.json). Writes OUT/baselines.json (every run), OUT/baselines.md (tables) and
OUT/baselines_ate.png (ATE per configuration for all estimators).

Usage: tools/compare_baselines.py [--data DIR] [--seeds N] [--estimators LIST] [--quick] --out DIR
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.environ.get("TIL_BUILD_DIR", os.path.join(ROOT, "build"))
TOOL = os.path.join(BUILD, "devel", "lib", "toa_imu_localization", "offline_run")
SCEN = [("quadriga_industrial_los", "QuaDRiGa"), ("3gpp_38901_indoor_los", "3GPP"), ("mmmagic_indoor_los", "mmMAGIC")]
ESTS = ["graph", "gtsam", "eskf", "pf", "multilateration"]


def run_one(est, scen, nbs, mode, seed, data, duration, out, bs_file=None):
    cmd = [TOOL, "--estimator", est, "--scenario", scen, "--mode", mode, "--num-bs", str(nbs), "--seed", str(seed),
           "--out", out, "--quiet"] + (["--bs-file", bs_file] if bs_file else [])
    if data:
        cmd += ["--data", data]
    if duration:
        cmd += ["--duration", str(duration)]
    t = time.time()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.time() - t
    rec = {"estimator": est, "scenario": scen, "num_bs": nbs, "mode": mode, "seed": seed, "wall_s": wall,
           "exit": os.waitstatus_to_exitcode(status)}
    if rec["exit"] != 0:
        rec["error"] = "exit %d" % rec["exit"]
        return rec
    m = json.load(open(os.path.join(out, "metrics.json")))
    ev = m.get("evaluation") or {}
    rec.update({"ate_m": m["ate_smoothed_m"], "ate_online_m": m["ate_online_m"],
                "e_z_m": m["rmse_xyz_smoothed_m"][2] if m["ate_smoothed_m"] is not None else None,
                "rpe_t_m": (ev.get("rpe_consecutive") or {}).get("trans_m"),
                "rpe_r_deg": (ev.get("rpe_consecutive") or {}).get("rot_deg"),
                "update_mean_ms": m["timing_ms"]["mean"], "update_p95_ms": m["timing_ms"]["p95"],
                "num_updates": m["num_nodes"], "rejected": m["rejected_inputs"], "diagnostics": m.get("diagnostics")})
    if est == "gtsam":
        rec["cpu_s"], rec["max_rss_mb"] = m["cpu_s"], m["max_rss_kb"] / 1024.0
        rec["gtsam_factorization"] = m.get("gtsam_factorization")
    else:
        rec["cpu_s"], rec["max_rss_mb"] = ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024.0
    return rec


def mean(xs):
    xs = [x for x in xs if x is not None]
    return statistics.mean(xs) if xs else None


def f(x, d=3):
    return "n/a" if x is None else ("%.*f" % (d, x))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=os.environ.get("TIL_EUROC_DIR", os.path.join(ROOT, "data", "euroc_V1_01_easy")))
    ap.add_argument("--bs-file", help="deployment file passed to offline_run (default: config/base_stations.yaml)")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--estimators", default=",".join(ESTS))
    ap.add_argument("--quick", action="store_true", help="15 s of the synthetic flight, mmMAGIC 5 BSs paper mode, 1 seed")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    if not os.path.exists(TOOL):
        sys.exit("compare_baselines: %s is missing (scripts/compare_baselines builds it)" % TOOL)
    ests = a.estimators.split(",")
    if "gtsam" in ests and not os.path.exists(os.path.join(ROOT, ".venv", "bin", "python")):
        print("compare_baselines: no .venv (scripts/install_deps): skipping gtsam", file=sys.stderr)
        ests.remove("gtsam")
    if a.quick:
        configs, modes, seeds, data, duration = [("mmmagic_indoor_los", 5)], ["paper"], [1], None, 15.0
    else:
        configs = [(s, k) for s, _ in SCEN for k in (2, 3, 4, 5)]
        modes, seeds, data, duration = ["paper", "refined"], list(range(1, a.seeds + 1)), a.data, 0.0
    os.makedirs(a.out, exist_ok=True)
    runs = []
    n_total = len(configs) * len(modes) * len(seeds) * len(ests)
    for scen, nbs in configs:
        for mode in modes:
            for seed in seeds:
                for est in ests:
                    out = os.path.join(a.out, "runs", "%s_%dbs_%s_s%d" % (scen, nbs, mode, seed), est)
                    r = run_one(est, scen, nbs, mode, seed, data, duration, out, a.bs_file)
                    runs.append(r)
                    print("[%d/%d] %-16s %-24s %d BSs %-7s seed %d: ATE %s m, %.1f s" % (
                        len(runs), n_total, est, scen, nbs, mode, seed, f(r.get("ate_m")), r["wall_s"]), flush=True)
    label = dict(SCEN)
    md = ["# Estimators compared", "",
          "Data: %s; ranges: 5G NR TOA from the signal layer (paper and refined detector modes); seeds %s. ATE, E_z "
          "unaligned, final estimate of every epoch against the nearest ground-truth pose (20 ms); RPE at consecutive "
          "evaluated poses; update time per epoch/node; CPU and max RSS per whole run." % (
              "synthetic flight, first 15 s" if a.quick else data, ",".join(map(str, seeds))), ""]
    md += ["## ATE [m] per configuration (mean over seeds)", "",
           "| scenario | BSs | mode | " + " | ".join(ests) + " |", "|---|---|---|" + "---|" * len(ests)]
    rows = []
    for scen, nbs in configs:
        for mode in modes:
            cells = []
            for est in ests:
                sel = [r for r in runs if r["scenario"] == scen and r["num_bs"] == nbs and r["mode"] == mode and
                       r["estimator"] == est]
                cells.append(mean([r.get("ate_m") for r in sel]))
            rows.append(("%s %d %s" % (label[scen], nbs, mode[0]), cells))
            md.append("| %s | %d | %s | %s |" % (label[scen], nbs, mode, " | ".join(f(c) for c in cells)))
    md += ["", "## Per estimator (mean over all configurations and seeds)", "",
           "| estimator | ATE [m] | E_z [m] | RPE_t [m] | RPE_R [deg] | online ATE [m] | update mean [ms] | "
           "update p95 [ms] | CPU per run [s] | peak RSS [MB] | runs without output |", "|---|" + "---|" * 10]
    summary = {}
    for est in ests:
        sel = [r for r in runs if r["estimator"] == est]
        s = {k: mean([r.get(k) for r in sel]) for k in ("ate_m", "e_z_m", "rpe_t_m", "rpe_r_deg", "ate_online_m",
                                                         "update_mean_ms", "update_p95_ms", "cpu_s", "max_rss_mb")}
        s["failed_runs"] = sum(1 for r in sel if r.get("ate_m") is None)
        summary[est] = s
        md.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %d |" % (
            est, f(s["ate_m"]), f(s["e_z_m"]), f(s["rpe_t_m"], 4), f(s["rpe_r_deg"]), f(s["ate_online_m"]),
            f(s["update_mean_ms"]), f(s["update_p95_ms"]), f(s["cpu_s"], 2), f(s["max_rss_mb"], 1), s["failed_runs"]))
    md += ["", "multilateration: position only (RPE_R n/a), 5 Hz fixes, no fix with fewer than 4 BSs (n/a). The "
           "ATE means average over the configurations each estimator produced output for."]
    json.dump({"data": data, "seeds": seeds, "quick": a.quick, "runs": runs, "summary": summary},
              open(os.path.join(a.out, "baselines.json"), "w"), indent=1)
    open(os.path.join(a.out, "baselines.md"), "w").write("\n".join(md) + "\n")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(max(6, 0.6 * len(rows)), 4))
        x = list(range(len(rows)))
        for j, est in enumerate(ests):
            ys = [c[j] if c[j] is not None else float("nan") for _, c in rows]
            ax.plot(x, ys, marker="o", label=est)
        ax.set_xticks(x)
        ax.set_xticklabels([r[0] for r in rows], rotation=70, fontsize=7)
        ax.set_yscale("log")
        ax.set_ylabel("ATE [m] (log)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(a.out, "baselines_ate.png"), dpi=120)
    except ImportError:
        print("compare_baselines: matplotlib missing (python3-matplotlib): no plot", file=sys.stderr)
    print("\n".join(md))
    print("written: %s/baselines.md, baselines.json, baselines_ate.png" % a.out)


if __name__ == "__main__":
    main()
