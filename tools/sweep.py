#!/usr/bin/env python3
"""The one sweep driver: runs the C++ tools over a grid of settings and tabulates the results.

Subcommands (each `tools/sweep.py SUBCOMMAND --help`):
  gaussian     BS counts x Gaussian range sigmas with the graph estimator on a flight (optionally GTSAM iSAM2 on
               each cell's dumped problem): a Markdown table on stdout (README's grid; tools/offline_grid.py)
  robust       outlier protection settings x range sources, clean and with a fault: OUT/robust.md
  tune         noise-parameter grid of the baselines on the synthetic flight: OUT/tuning.json, OUT/tuning.md
  compare      every estimator on the paper's 12 configurations x 2 TOA modes x seeds: OUT/baselines.json,
               OUT/baselines.md, OUT/baselines_ate.png (scripts/compare_baselines)
  gtsam        GTSAM iSAM2 on problems made by make_test_problem.py, BS counts x sigmas x factorisations:
               WORK/summary.md (docs/gtsam_reference.md; run with the project's .venv)
  bench-gtsam  our smoother against GTSAM iSAM2 on one dumped problem: OUT/bench.json (scripts/bench_vs_gtsam)
  real         the real UWB flights (UTIL) x estimators x bias handling: OUT/report.md, OUT/results.json,
               OUT/figures/real_ate.png (scripts/experiment --suite real)
  nlos         the radio layer's NLOS scenarios x robust kernels x estimators on a EuRoC flight: OUT/report.md,
               OUT/results.json, OUT/figures/robust_ate.png (scripts/experiment --suite robust)

Every run is a C++ tool (offline_run, or gtsam_isam2.py on a dumped problem); every trajectory error comes from
the C++ evaluation (offline_run's metrics.json, or the evaluate tool through evaluate()), never from Python code of
its own. Runs with Debian's /usr/bin/python3 (plots: python3-matplotlib); GTSAM runs go through the project's .venv.
"""
import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.environ.get("TIL_BUILD_DIR", os.path.join(ROOT, "build"))
BIN = os.path.join(BUILD, "devel", "lib", "toa_imu_localization")
VENV_PY = os.path.join(ROOT, ".venv", "bin", "python")
DEFAULT_DATA = os.environ.get("TIL_EUROC_DIR", os.path.join(ROOT, "data", "euroc_V1_01_easy"))
DEFAULT_BS_FILE = os.path.join(ROOT, "config", "base_stations.yaml")
SCENARIOS = [("quadriga_industrial_los", "QuaDRiGa"), ("3gpp_38901_indoor_los", "3GPP"),
             ("mmmagic_indoor_los", "mmMAGIC")]


class SweepError(RuntimeError):
    pass


# ---- The grid engine and the runs -----------------------------------------------------------------------------

def grid(axes):
    """Every combination of the axes (a dict name -> list of values, in order), as dicts, first axis slowest."""
    keys = list(axes)
    return [dict(zip(keys, values)) for values in itertools.product(*[axes[k] for k in keys])]


def tool(name):
    """Path of the C++ tool NAME, built first if it is missing (scripts/* wrappers rebuild it when sources change)."""
    path = os.path.join(BIN, name)
    if not os.path.exists(path):
        r = subprocess.run(["bash", "-c", 'source "$0/scripts/lib/common.sh" && til_build "$1"', ROOT, name],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, universal_newlines=True)
        if r.returncode != 0 or not os.path.exists(path):
            raise SweepError("cannot build %s: %s" % (path, r.stderr.strip()[-2000:]))
    return path


def offline_run(out, estimator="graph", data=None, num_bs=5, seed=1, scenario=None, mode=None, range_sigma=None,
                duration=0.0, settings=None, extra=(), bs_file=None):
    """Run offline_run into OUT. Returns a dict: exit (status), wall_s, cpu_s and max_rss_mb of the process (wait4),
    metrics (its metrics.json, None if it failed). num_bs None: every station of the deployment."""
    # GTSAM: scripts/offline_run takes the steps (the graph's run dumps the problem, gtsam_isam2.py solves it, the
    # tool reports the estimate).
    exe = os.path.join(ROOT, "scripts", "offline_run") if estimator == "gtsam" else tool("offline_run")
    cmd = [exe, "--estimator", estimator, "--seed", str(seed), "--out", out, "--quiet"]
    if num_bs is not None:
        cmd += ["--num-bs", str(num_bs)]
    if data:
        cmd += ["--data", data]
    if bs_file:
        cmd += ["--bs-file", bs_file]
    if scenario:
        cmd += ["--scenario", scenario, "--mode", mode or "paper"]
    if range_sigma is not None:
        cmd += ["--range-sigma", str(range_sigma)]
    if duration:
        cmd += ["--duration", str(duration)]
    for k, v in (settings or {}).items():
        cmd += ["--set", "%s=%s" % (k, v)]
    cmd += list(extra)
    t = time.time()
    with tempfile.TemporaryFile(mode="w+") as err:
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
        _, status, ru = os.wait4(p.pid, 0)
        err.seek(0)
        lines = [l for l in err.read().splitlines() if not l.startswith("warning: ")]
    res = {"exit": os.waitstatus_to_exitcode(status), "wall_s": time.time() - t,
           "cpu_s": ru.ru_utime + ru.ru_stime, "max_rss_mb": ru.ru_maxrss / 1024.0, "metrics": None,
           "stderr": "\n".join(lines[-5:])}
    if res["exit"] == 0:
        res["metrics"] = load_json(os.path.join(out, "metrics.json"))
    return res


def check_run(r, out):
    """SweepError with offline_run's own message unless the run r (of offline_run()) into out succeeded."""
    if r["exit"] != 0:
        raise SweepError("offline_run failed (exit %d) for %s: %s" % (r["exit"], out, r["stderr"]))


def evaluate(est, gt, max_dt=0.02, align=False):
    """The C++ evaluation record (tools/evaluate.cpp, docs/evaluation.md) of trajectory file EST against ground truth
    GT (file or dataset folder). SweepError with evaluate's message if it fails (e.g. no overlap)."""
    cmd = [tool("evaluate"), "--gt", gt, "--est", est, "--max-dt", repr(max_dt)] + (["--align"] if align else [])
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, universal_newlines=True)
    if p.returncode != 0:
        raise SweepError(p.stderr.strip() or "evaluate failed (exit %d)" % p.returncode)
    return json.loads(p.stdout)


def solve_gtsam(problem, out_dir, gt=None, factorizations=("CHOLESKY", "QR"), extra=()):
    """GTSAM iSAM2 (tools/gtsam_isam2.py, .venv) on a dumped problem, trying the factorisations in order until one
    does not throw; out_dir(FACTORIZATION) names each one's output folder. Returns (timing.json of the last one
    tried, with "factorization", and notes about the ones that threw)."""
    py = VENV_PY if os.path.exists(VENV_PY) else None
    if py is None:
        raise SweepError("GTSAM needs the project's Python environment %s: run scripts/install_deps" % VENV_PY)
    notes, t = [], None
    for fact in factorizations:
        gdir = out_dir(fact)
        cmd = [py, os.path.join(ROOT, "tools", "gtsam_isam2.py"), problem, "--out", gdir, "--factorization", fact,
               "--quiet"] + (["--gt", gt] if gt else []) + list(extra)
        r = subprocess.run(cmd)
        if r.returncode not in (0, 3):
            raise SweepError("gtsam_isam2.py failed (%d) for %s" % (r.returncode, gdir))
        t = load_json(os.path.join(gdir, "timing.json"))
        t["factorization"] = fact
        if not t.get("failed"):
            break
        notes.append("GTSAM iSAM2 with %s threw at node %s (%s); " % (fact, t.get("failed_at_node"),
                                                                     (t.get("failure") or "")[:120]))
    return t, notes


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        raise SweepError("%s: %s" % (path, e))


def find_groundtruth(data_dir):
    """Path of the ground-truth file of a dataset folder (the C++ loadGroundTruth's search order), or None."""
    for cand in ("mav0/state_groundtruth_estimate0/data.csv", "state_groundtruth_estimate0/data.csv",
                 "groundtruth_ns.csv", "groundtruth.csv"):
        p = os.path.join(data_dir, cand)
        if os.path.exists(p):
            return p
    return None


def mean(xs):
    xs = [x for x in xs if x is not None]
    return statistics.mean(xs) if xs else None


def fmt(x, d=3):
    return "n/a" if x is None else ("%.*f" % (d, x))


# ---- robust: outlier protection settings x range sources x faults ---------------------------------------------

ROBUST_PROTECTIONS = [("none", "none", 0), ("huber", "huber", 0), ("cauchy", "cauchy", 0), ("gate 4", "none", 4),
                      ("huber + gate 4", "huber", 4), ("huber + gate 6", "huber", 6)]
ROBUST_SOURCES = [("Gaussian 0.18 m", None, None), ("mmMAGIC paper", "mmmagic_indoor_los", "paper"),
                  ("mmMAGIC refined", "mmmagic_indoor_los", "refined"), ("3GPP paper", "3gpp_38901_indoor_los", "paper"),
                  ("Industrial paper", "quadriga_industrial_los", "paper")]


def cmd_robust(a):
    """Smoothed / online ATE for each protection setting on each range source, clean and with the fault."""
    rows = []
    for label, scen, mode in ROBUST_SOURCES:
        for fault in ["", a.fault]:
            for name, kernel, gate in ROBUST_PROTECTIONS:
                d = os.path.join(a.out, "%s_%s_%s" % (scen or "gaussian", mode or "", "fault" if fault else "clean"),
                                 name.replace(" ", "").replace("+", "_").replace("(default)", ""))
                extra = ["--fault", fault] if fault else []
                r = offline_run(d, data=a.data, bs_file=a.bs_file, num_bs=a.num_bs, seed=a.seed, scenario=scen,
                                mode=mode, range_sigma=None if scen else 0.18, extra=extra,
                                settings={"range_robust_kernel": kernel, "range_robust_threshold": 3.0,
                                          "range_gate_sigmas": gate})
                check_run(r, d)
                rows.append((label, fault, name, r["metrics"]))
                print("%-18s %-20s %-24s ATE %.4f / %.4f m" % (label, fault or "clean", name, r["metrics"]["ate_smoothed_m"],
                                                                 r["metrics"]["ate_online_m"]), flush=True)
    md = ["| range source | protection | clean: ATE smoothed / online [m] | %s: ATE smoothed / online [m] | ratio to "
          "clean without protection (smoothed / online) |" % a.fault, "|---|---|---|---|---|"]
    by = {(l, f, n): m for l, f, n, m in rows}
    for label, _, _ in ROBUST_SOURCES:
        ref = by[(label, "", "none")]
        for name, _, _ in ROBUST_PROTECTIONS:
            c, f = by[(label, "", name)], by[(label, a.fault, name)]
            md.append("| %s | %s | %.4f / %.4f | %.4f / %.4f | %.2f / %.2f |" % (
                label, name, c["ate_smoothed_m"], c["ate_online_m"], f["ate_smoothed_m"], f["ate_online_m"],
                f["ate_smoothed_m"] / ref["ate_smoothed_m"], f["ate_online_m"] / ref["ate_online_m"]))
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "robust.md"), "w") as fh:
        fh.write("\n".join(md) + "\n")
    print("\n".join(md))
    print("written: " + os.path.join(a.out, "robust.md"))


# ---- gaussian: BS counts x Gaussian range sigmas ---------------------------------------------------------------

def cmd_gaussian(a):
    rows = []
    gt_file = find_groundtruth(a.data) if a.gtsam else None
    for cell in grid({"num_bs": a.num_bs, "sigma": a.sigma}):
        k, s = cell["num_bs"], cell["sigma"]
        d = os.path.join(a.out, "bs%d_sigma%.2f" % (k, s))
        r = offline_run(d, data=a.data, num_bs=k, range_sigma=s, seed=a.seed, bs_file=a.bs_file)
        check_run(r, d)
        g = solve_gtsam(os.path.join(d, "problem"), lambda f, d=d: os.path.join(d, "gtsam_" + f.lower()),
                        gt_file)[0] if a.gtsam else None
        rows.append((k, s, r["metrics"], g))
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
            nan = float("nan")
            line += " %.3f%s | %.3f | %.2f / %.2f |" % (
                g.get("ate_m") if g.get("ate_m") is not None else nan, fact,
                g.get("ate_online_m") if g.get("ate_online_m") is not None else nan,
                g["median_ms"] or nan, g["max_ms"] or nan)
        print(line)


# ---- tune: noise-parameter grids of the baselines on the synthetic flight -------------------------------------

TUNE_GRIDS = {
    # The default model (rao_blackwellized); --estimators pf_sir sweeps the plain bootstrap filter.
    "pf": {"particles": [250, 1000, 2000], "gyro_noise": [0.005, 0.02, 0.05], "acc_noise": [0.1, 0.3, 1.0],
           "range_sigma_scale": [1.0, 2.0, 3.0]},
    "pf_sir": {"model": ["sir"], "particles": [500, 1000, 2000], "gyro_noise": [0.02, 0.05], "acc_noise": [0.1, 0.3],
               "range_sigma_scale": [1.0, 2.0, 3.0]},
    "eskf": {"acc_noise_scale": [1, 3, 10, 30], "gyro_noise_scale": [1, 3, 10], "range_sigma_scale": [1.0, 1.5, 2.0]},
    "multilateration": {"max_condition": [1e3, 1e4, 1e6], "max_chi2_per_dof": [0, 9, 25]},
}
TUNE_QUICK = {
    "pf": {"particles": [300], "gyro_noise": [0.05], "range_sigma_scale": [2.0]},
    "pf_sir": {"model": ["sir"], "particles": [300], "gyro_noise": [0.05], "range_sigma_scale": [2.0]},
    "eskf": {"acc_noise_scale": [1, 10]},
    "multilateration": {"max_condition": [1e6]},
}


def tune_run(est, settings, seed, out, duration, imu_noise_scale):
    r = offline_run(out, estimator=est.split("_")[0], scenario="mmmagic_indoor_los", mode="paper", num_bs=5,
                    seed=seed, duration=duration, settings=settings,
                    extra=["--imu-noise-scale", str(imu_noise_scale)])
    check_run(r, out)
    m = r["metrics"]
    return {"ate_m": m["ate_smoothed_m"], "ate_online_m": m["ate_online_m"], "mean_ms": m["timing_ms"]["mean"],
            "p95_ms": m["timing_ms"]["p95"], "cpu_s": m["cpu_s"], "diagnostics": m.get("diagnostics", {})}


def cmd_tune(a):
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
        if not a.grid and est not in TUNE_GRIDS:
            raise SweepError("tune: no grid for estimator '%s' (known: %s)" % (est, ", ".join(TUNE_GRIDS)))
        axes = json.loads(a.grid) if a.grid else (TUNE_QUICK if a.quick else TUNE_GRIDS)[est]
        if est == "pf_sir" and a.grid:
            axes = dict({"model": ["sir"]}, **axes)
        keys = list(axes)
        rows = []
        for settings in grid(axes):
            per_seed = []
            for scale in scales:
                for seed in seeds:
                    out = os.path.join(a.out, "runs", est, "_".join("%s%s" % kv for kv in settings.items()),
                                       "seed%d_imu%g" % (seed, scale))
                    per_seed.append(tune_run(est, settings, seed, out, duration, scale))
            ates = [r["ate_m"] for r in per_seed if r["ate_m"] is not None]
            row = {"settings": settings, "runs": per_seed,
                   "ate_mean_m": statistics.mean(ates) if ates else None,
                   "ate_online_mean_m": statistics.mean([r["ate_online_m"] for r in per_seed
                                                         if r["ate_online_m"] is not None] or [float("nan")]),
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
    with open(os.path.join(a.out, "tuning.json"), "w") as f:
        json.dump({"seeds": seeds, "imu_noise_scales": scales, "duration_s": duration, "results": results}, f,
                  indent=1)
    with open(os.path.join(a.out, "tuning.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    print("written: %s, %s" % (os.path.join(a.out, "tuning.json"), os.path.join(a.out, "tuning.md")))


# ---- compare: every estimator on the paper's configurations ---------------------------------------------------

COMPARE_ESTIMATORS = ["graph", "gtsam", "eskf", "pf", "multilateration"]


def compare_run(est, scen, nbs, mode, seed, data, duration, out, bs_file=None):
    r = offline_run(out, estimator=est, data=data, num_bs=nbs, seed=seed, scenario=scen, mode=mode, duration=duration,
                    bs_file=bs_file)
    rec = {"estimator": est, "scenario": scen, "num_bs": nbs, "mode": mode, "seed": seed, "wall_s": r["wall_s"],
           "exit": r["exit"]}
    if r["exit"] != 0:
        rec["error"] = "exit %d" % r["exit"]
        return rec
    m = r["metrics"]
    ev = m.get("evaluation") or {}
    rec.update({"ate_m": m["ate_smoothed_m"], "ate_online_m": m["ate_online_m"],
                "e_z_m": m["rmse_xyz_smoothed_m"][2] if m["ate_smoothed_m"] is not None else None,
                "rpe_t_m": (ev.get("rpe_consecutive") or {}).get("trans_m"),
                "rpe_r_deg": (ev.get("rpe_consecutive") or {}).get("rot_deg"),
                "update_mean_ms": m["timing_ms"]["mean"], "update_p95_ms": m["timing_ms"]["p95"],
                "num_updates": m["num_nodes"], "rejected": m["rejected_inputs"], "diagnostics": m.get("diagnostics")})
    if est == "gtsam":  # the GTSAM Python process alone, as gtsam_isam2.py measured itself
        rec["cpu_s"], rec["max_rss_mb"] = m["cpu_s"], m["max_rss_kb"] / 1024.0
        rec["gtsam_factorization"] = m.get("gtsam_factorization")
    else:
        rec["cpu_s"], rec["max_rss_mb"] = r["cpu_s"], r["max_rss_mb"]
    return rec


def cmd_compare(a):
    tool("offline_run")
    ests = a.estimators.split(",")
    if "gtsam" in ests and not os.path.exists(VENV_PY):
        print("compare_baselines: no .venv (scripts/install_deps): skipping gtsam", file=sys.stderr)
        ests.remove("gtsam")
    if a.quick:
        configs, modes, seeds, data, duration = [("mmmagic_indoor_los", 5)], ["paper"], [1], None, 15.0
    else:
        configs = [(s, k) for s, _ in SCENARIOS for k in (2, 3, 4, 5)]
        modes, seeds, data, duration = ["paper", "refined"], list(range(1, a.seeds + 1)), a.data, 0.0
    os.makedirs(a.out, exist_ok=True)
    runs = []
    cells = grid({"config": configs, "mode": modes, "seed": seeds, "estimator": ests})
    for c in cells:
        (scen, nbs), mode, seed, est = c["config"], c["mode"], c["seed"], c["estimator"]
        out = os.path.join(a.out, "runs", "%s_%dbs_%s_s%d" % (scen, nbs, mode, seed), est)
        r = compare_run(est, scen, nbs, mode, seed, data, duration, out, a.bs_file)
        runs.append(r)
        print("[%d/%d] %-16s %-24s %d BSs %-7s seed %d: ATE %s m, %.1f s" % (
            len(runs), len(cells), est, scen, nbs, mode, seed, fmt(r.get("ate_m")), r["wall_s"]), flush=True)
    label = dict(SCENARIOS)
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
            cells_ate = []
            for est in ests:
                sel = [r for r in runs if r["scenario"] == scen and r["num_bs"] == nbs and r["mode"] == mode and
                       r["estimator"] == est]
                cells_ate.append(mean([r.get("ate_m") for r in sel]))
            rows.append(("%s %d %s" % (label[scen], nbs, mode[0]), cells_ate))
            md.append("| %s | %d | %s | %s |" % (label[scen], nbs, mode, " | ".join(fmt(c) for c in cells_ate)))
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
            est, fmt(s["ate_m"]), fmt(s["e_z_m"]), fmt(s["rpe_t_m"], 4), fmt(s["rpe_r_deg"]), fmt(s["ate_online_m"]),
            fmt(s["update_mean_ms"]), fmt(s["update_p95_ms"]), fmt(s["cpu_s"], 2), fmt(s["max_rss_mb"], 1),
            s["failed_runs"]))
    md += ["", "multilateration: position only (RPE_R n/a), 5 Hz fixes, no fix with fewer than 4 BSs (n/a). The "
           "ATE means average over the configurations each estimator produced output for."]
    with open(os.path.join(a.out, "baselines.json"), "w") as f:
        json.dump({"data": data, "seeds": seeds, "quick": a.quick, "runs": runs, "summary": summary}, f, indent=1)
    with open(os.path.join(a.out, "baselines.md"), "w") as f:
        f.write("\n".join(md) + "\n")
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


# ---- gtsam: GTSAM iSAM2 on made problems ------------------------------------------------------------------------

def cmd_gtsam(a):
    py = VENV_PY if os.path.exists(VENV_PY) else sys.executable
    rows = []
    for cell in grid({"num_bs": a.num_bs, "sigma": a.sigma}):
        k, s = cell["num_bs"], cell["sigma"]
        prob = os.path.join(a.work, "problem_bs%d_s%.2f" % (k, s))
        cmd = [py, os.path.join(ROOT, "tools", "make_test_problem.py"), "--out", prob, "--num-bs", str(k),
               "--sigma", str(s), "--seed", str(a.seed)]
        if a.duration is not None:
            cmd += ["--duration", str(a.duration)]
        if a.euroc:
            cmd += ["--euroc", a.euroc]
        if a.integration_sigma is not None:
            cmd += ["--integration-sigma", str(a.integration_sigma)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        gt = os.path.join(load_json(os.path.join(prob, "problem.json"))["source"]["euroc"], "groundtruth_ns.csv")
        for fac in a.factorization:
            out = os.path.join(a.work, "result_bs%d_s%.2f_%s" % (k, s, fac.lower()))
            t = solve_gtsam(prob, lambda f, out=out: out, gt, (fac,))[0]
            rows.append((k, s, fac, t))
            print("K=%d sigma=%.2f %-8s %s" % (k, s, fac, (
                "FAILED at node %s" % t["failed_at_node"]) if t["failed"] else
                "ATE %.3f m, online %.3f m, median %.2f ms" % (t["ate_m"], t["ate_online_m"], t["median_ms"])),
                flush=True)
    lines = ["| BSs | sigma (m) | factorisation | ATE (m) | E_x | E_y | E_z | online ATE (m) | mean ms | median ms "
             "| p95 ms | max ms | total s | note |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    f3 = lambda x: "-" if x is None else "%.3f" % x  # noqa: E731
    f2 = lambda x: "-" if x is None else "%.2f" % x  # noqa: E731
    for k, s, fac, t in rows:
        note = "threw at node %d: %s" % (t["failed_at_node"], (t["failure"] or "").split("\n")[0][:60]) \
            if t["failed"] else ""
        xyz = t.get("rmse_xyz_m") or [None] * 3
        ate = ["-"] * 5 if t["failed"] else [f3(t["ate_m"])] + [f3(x) for x in xyz] + [f3(t["ate_online_m"])]
        note = ("%d/%d updates" % (t["num_updates"], t["num_nodes"]) + ("; " + note if note else ""))
        lines.append("| %d | %.2f | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            k, s, fac, " | ".join(ate), f2(t["mean_ms"]), f2(t["median_ms"]), f2(t["p95_ms"]), f2(t["max_ms"]),
            f2(t["total_s"]), note))
    summary = "\n".join(lines) + "\n"
    with open(os.path.join(a.work, "summary.md"), "w") as f:
        f.write(summary)
    print(summary)


# ---- bench-gtsam: our smoother against GTSAM iSAM2 on one problem ---------------------------------------------

# The graphs bench-gtsam measures (--cases): estimator settings and offline_run's measurement type of the Gaussian
# ranges. docs/gtsam_reference.md, "Bias and clock states".
BENCH_CASES = {
    "white": ({}, "toa"),
    "constant_bias": ({"range_bias_model": "constant"}, "toa"),
    "random_walk_bias": ({"range_bias_model": "random_walk"}, "toa"),
    "gauss_markov_bias": ({"range_bias_model": "gauss_markov"}, "toa"),
    "clock_pseudorange": ({"clock_model": "two_state"}, "pseudorange"),
    "tdoa": ({}, "tdoa"),
}
BENCH_TARGET_RATIO = 0.2   # median update, ours / GTSAM iSAM2 (README's speed target)


def bench_one(a, out, case, extra_settings):
    """One bench-gtsam case into OUT: ours (with and without the work budget) and GTSAM on ours' dump."""
    os.makedirs(out, exist_ok=True)
    case_settings, mtype = BENCH_CASES[case]
    ours_dir = os.path.join(out, "ours")
    # The model GTSAM is given (the problem format has no robust kernel): plain Gaussian range factors.
    model = dict({"range_robust_kernel": "none"}, **case_settings)
    model.update(extra_settings)
    extra = ["--measurement-type", mtype]
    load0 = os.getloadavg()[0]
    r = offline_run(ours_dir, data=a.data, bs_file=a.bs_file, num_bs=a.num_bs, range_sigma=a.range_sigma, seed=a.seed,
                    duration=a.duration, settings=model, extra=extra)
    check_run(r, ours_dir)
    ours = r["metrics"]
    # The same run without the smoother's per-update work budget, as a reference measured in this run.
    nob_dir = os.path.join(out, "ours_no_budget")
    rn = offline_run(nob_dir, data=a.data, bs_file=a.bs_file, num_bs=a.num_bs, range_sigma=a.range_sigma, seed=a.seed,
                     duration=a.duration, settings=dict(model, relinearize_max_depth=0, backsubstitute_max_groups=0),
                     extra=extra)
    check_run(rn, nob_dir)
    nob = rn["metrics"]
    problem = os.path.join(ours_dir, "problem")
    if not os.path.exists(os.path.join(problem, "problem.json")):
        why = os.path.join(problem, "NOT_WRITTEN.txt")
        raise SweepError("%s: no problem was dumped%s" % (
            problem, ": " + open(why).read().strip() if os.path.exists(why) else ""))
    # Ground truth for GTSAM's ATE: the same evaluation (nearest within 20 ms) on the dataset's ground truth.
    gt = find_groundtruth(a.data)
    g, notes = solve_gtsam(problem, lambda f: os.path.join(out, "gtsam_" + f.lower()), gt)
    fact_used = g.get("factorization", "?")
    custom = None
    native_ranges = any(k.startswith("RangeFactor") for k in (g.get("factors") or {}))
    if a.custom_ranges and native_ranges and not g.get("failed"):
        # The same graph with the TOA / RTT ranges as CustomFactor (Python callbacks) instead of GTSAM's C++ range
        # factors, with the factorisation that worked: what a Python error function costs GTSAM.
        c, cnotes = solve_gtsam(problem, lambda f: os.path.join(out, "gtsam_custom_" + f.lower()), gt,
                                factorizations=(fact_used,), extra=["--custom-ranges", "--time-linearize"])
        notes += cnotes
        custom = {"failed": bool(c.get("failed")), "median_ms": c.get("median_ms"), "mean_ms": c.get("mean_ms"),
                  "p95_ms": c.get("p95_ms"), "max_ms": c.get("max_ms"), "total_s": c.get("total_s"),
                  "ate_m": c.get("ate_m"), "factors": c.get("factors"),
                  "linearize_ranges": c.get("linearize_ranges")}
    ours_t = ours["timing_ms"]
    res = {
        "data": a.data, "num_bs": a.num_bs, "range_sigma_m": a.range_sigma, "seed": a.seed,
        "case": case, "measurement_type": mtype, "settings": model, "loadavg_1min_start": load0,
        "ours": {"median_ms": ours_t["median"], "mean_ms": ours_t["mean"], "p95_ms": ours_t["p95"],
                 "max_ms": ours_t["max"], "total_s": ours["timing_total_s"], "ate_m": ours["ate_smoothed_m"],
                 "ate_online_m": ours["ate_online_m"],
                 "final_refinement_ms": ours.get("final_refinement", {}).get("time_ms")},
        "gtsam": {"factorization": fact_used, "failed": bool(g.get("failed")), "median_ms": g.get("median_ms"),
                  "mean_ms": g.get("mean_ms"), "p95_ms": g.get("p95_ms"), "max_ms": g.get("max_ms"),
                  "total_s": g.get("total_s"), "ate_m": g.get("ate_m"), "ate_online_m": g.get("ate_online_m"),
                  "factors": g.get("factors")},
        "ours_no_budget": {"median_ms": nob["timing_ms"]["median"], "mean_ms": nob["timing_ms"]["mean"],
                           "p95_ms": nob["timing_ms"]["p95"], "max_ms": nob["timing_ms"]["max"],
                           "total_s": nob["timing_total_s"], "ate_m": nob["ate_smoothed_m"],
                           "ate_online_m": nob["ate_online_m"]},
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
    if custom is not None:
        res["gtsam_custom_ranges"] = custom
        res["custom_ranges_slowdown"] = (custom["median_ms"] / gg["median_ms"]
                                         if custom["median_ms"] and gg["median_ms"] else None)
        res["median_ratio_vs_custom_ranges"] = (ours_t["median"] / custom["median_ms"]
                                                if custom["median_ms"] else None)
    with open(os.path.join(out, "bench.json"), "w") as f:
        json.dump(res, f, indent=2)
    return res


def print_bench(a, res, path):
    nan = float("nan")
    n = lambda x: nan if x is None else x  # noqa: E731
    gg = res["gtsam"]
    print("bench_vs_gtsam: %s, %d BSs, range sigma %.2f m, seed %d, case %s (%s ranges)" % (
        a.data, a.num_bs, a.range_sigma, a.seed, res["case"], res["measurement_type"]))
    print("%-26s %10s %10s %10s %10s %10s %10s" % ("per update (ms)", "median", "mean", "p95", "max", "total s",
                                                   "ATE m"))
    rows = [("ours", res["ours"]), ("ours, no work budget", res["ours_no_budget"]),
            ("GTSAM iSAM2 " + gg["factorization"], gg)]
    if "gtsam_custom_ranges" in res:
        rows.append(("GTSAM, CustomFactor ranges", res["gtsam_custom_ranges"]))
    for name, o in rows:
        print("%-26s %10.3f %10.3f %10.3f %10.3f %10.3f %10.4f" % (
            name, n(o["median_ms"]), n(o["mean_ms"]), n(o["p95_ms"]), n(o["max_ms"]), n(o["total_s"]),
            n(o.get("ate_m"))))
    print("ratios ours/GTSAM: median %.3f, mean %.3f, max %.3f, total %.3f, ATE %.3f" % tuple(
        n(res[k]) for k in ("median_ratio", "mean_ratio", "max_ratio", "total_ratio", "ate_ratio")))
    if res.get("custom_ranges_slowdown") is not None:
        print("CustomFactor ranges: GTSAM median x%.2f of its native range factors" % res["custom_ranges_slowdown"])
        lz = res["gtsam_custom_ranges"].get("linearize_ranges")
        if lz:
            print("one range factor linearisation: native %.2f us, CustomFactor %.1f us (x%.0f)" % (
                lz["native_us_per_factor"], lz["custom_factor_us_per_factor"], lz["ratio"]))
    if res["notes"]:
        print("note: " + res["notes"])
    print("written: " + path)


def cmd_bench_gtsam(a):
    cases = a.cases or ["white"]
    for c in cases:
        if c not in BENCH_CASES:
            raise SweepError("--cases: unknown case '%s' (known: %s)" % (c, ", ".join(BENCH_CASES)))
    extra = {}
    for kv in a.set or []:
        k, eq, v = kv.partition("=")
        if not eq or not k:
            raise SweepError("--set needs KEY=VALUE, got '%s'" % kv)
        extra[k] = v
    os.makedirs(a.out, exist_ok=True)
    if len(cases) == 1:  # OUT/bench.json, as before --cases
        res = bench_one(a, a.out, cases[0], extra)
        print_bench(a, res, os.path.join(a.out, "bench.json"))
        return
    summary = {"data": a.data, "num_bs": a.num_bs, "range_sigma_m": a.range_sigma, "seed": a.seed,
               "target_median_ratio": BENCH_TARGET_RATIO, "cases": {}}
    for c in cases:
        res = bench_one(a, os.path.join(a.out, c), c, extra)
        print_bench(a, res, os.path.join(a.out, c, "bench.json"))
        print()
        summary["cases"][c] = {k: res.get(k) for k in ("median_ratio", "mean_ratio", "total_ratio", "ate_ratio",
                                                       "custom_ranges_slowdown", "median_ratio_vs_custom_ranges",
                                                       "loadavg_1min_start", "notes")}
        summary["cases"][c].update({"ours_median_ms": res["ours"]["median_ms"],
                                    "gtsam_median_ms": res["gtsam"]["median_ms"],
                                    "gtsam_factorization": res["gtsam"]["factorization"],
                                    "ate_ours_m": res["ours"]["ate_m"], "ate_gtsam_m": res["gtsam"]["ate_m"]})
    lines = ["| case | ours median ms | GTSAM median ms | ratio | target <= %.1f | GTSAM, CustomFactor ranges: x native |"
             " ATE ours / GTSAM m |" % BENCH_TARGET_RATIO, "|---|---|---|---|---|---|---|"]
    f3 = lambda x: "-" if x is None else "%.3f" % x  # noqa: E731
    for c, r in summary["cases"].items():
        ok = r["median_ratio"] is not None and r["median_ratio"] <= BENCH_TARGET_RATIO
        lines.append("| %s | %s | %s (%s) | %s | %s | %s | %s / %s |" % (
            c, f3(r["ours_median_ms"]), f3(r["gtsam_median_ms"]), r["gtsam_factorization"], f3(r["median_ratio"]),
            "yes" if ok else "NO", f3(r["custom_ranges_slowdown"]), f3(r["ate_ours_m"]), f3(r["ate_gtsam_m"])))
    table = "\n".join(lines) + "\n"
    with open(os.path.join(a.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    with open(os.path.join(a.out, "summary.md"), "w") as f:
        f.write(table)
    print(table)
    print("written: " + os.path.join(a.out, "summary.json") + ", " + os.path.join(a.out, "summary.md"))


# ---- real: the real UWB flights (UTIL) x estimators x bias handling ---------------------------------------------

REAL_ESTIMATORS = ["graph", "eskf", "pf", "multilateration"]
# (folder, measurements, config, bias handlings): the two-way-ranging flight with the per-anchor bias none /
# calibrated from the static log / estimated online; the TDOA flight without bias handling (the static log's
# calibration is of two-way ranges). docs/util_uwb.md.
REAL_CALIBRATION_LOG = "static_twr_log00"
REAL_TWR_BIASES = ["none", "calibrated", "online"]


def real_flights(util_dir):
    """Every flight folder under UTIL_DIR (imu.csv, anchors.csv and twr.csv or tdoa.csv; not the calibration log),
    sorted, as (folder, measurements, config, bias handlings): the shipped settings of its ranging kind, as
    offline_run picks them; two-way-ranging flights also with the calibrated and the online bias."""
    out = []
    for f in sorted(os.listdir(util_dir)):
        d = os.path.join(util_dir, f)
        if f == REAL_CALIBRATION_LOG or not all(os.path.exists(os.path.join(d, x)) for x in ("imu.csv", "anchors.csv")):
            continue
        if os.path.exists(os.path.join(d, "twr.csv")):
            out.append((f, "twr", "config/util_uwb.yaml", REAL_TWR_BIASES))
        elif os.path.exists(os.path.join(d, "tdoa.csv")):
            out.append((f, "tdoa", "config/util_uwb_tdoa.yaml", ["none"]))
    return out
# Multilateration needs 4 ranges per epoch and a 50 Hz node holds about 1.6: 10 Hz epochs (docs/util_uwb.md).
REAL_MULTILATERATION = {"node_rate_hz": 10, "range_time_tolerance_s": 0.0499, "toa_rate_hz": 1000,
                        "toa_hold_extra_s": 0.05}
REAL_KEYS = ("ate_smoothed_m", "ate_online_m", "ate_odometry_m")


def util_uwb_dir():
    """The UTIL folder that the tests use (test/scripts/util_uwb_data.sh: $TIL_UTIL_UWB_DIR, ../shared/data/util_uwb
    beside the source tree or beside the main checkout of a worktree), or None."""
    p = subprocess.run(["bash", "-c", 'root=$0; source "$0/test/scripts/util_uwb_data.sh"; echo "$util_dir"', ROOT],
                       stdout=subprocess.PIPE, universal_newlines=True)
    return p.stdout.strip() or None


def real_cell(a, flight, meas, config, est, bias, bias_file):
    """One cell of the real suite: offline_run on FLIGHT with ESTIMATOR and the bias handling. status "ok", "not
    applicable" (the estimator cannot use the flight's measurements or has no bias states: exit non-zero with
    offline_run's message, or not run) or "failed"."""
    rec = {"flight": flight, "measurements": meas, "estimator": est, "bias": bias, "config": config,
           "status": None, "exit": None, "note": ""}
    rec.update({k: None for k in REAL_KEYS})
    if bias == "online" and est != "graph":
        rec.update(status="not applicable", note="range-bias states exist only in the graph")
        return rec
    settings = dict(REAL_MULTILATERATION) if est == "multilateration" else {}
    if est != "graph":
        # The baselines have no heading search and no self-initialised prior yet (docs/util_uwb.md): they start
        # from the ground truth at take-off, as before the shipped settings became self-initialising.
        # They also keep the static log's IMU densities: the ESKF diverges on const3_tdoa2_obs1 with the graph's
        # raised floor (0.1 m/s^2/sqrt(Hz)), and the online adaptation is the graph's.
        settings.update(init_mode="ground_truth", acc_noise_density=2.7e-3, gyro_noise_density=3.1e-4)
        rec["note"] = "initialised from the ground truth, static IMU densities"
    if bias == "online":
        settings["range_bias_model"] = "constant"
    out = os.path.join(a.out, "runs", flight, "%s_%s" % (est, bias))
    r = offline_run(out, estimator=est, data=os.path.join(a.util_dir, flight), num_bs=None,
                    duration=a.duration, settings=settings, extra=["--config", os.path.join(ROOT, config)],
                    bs_file=bias_file if bias == "calibrated" else None)
    suite_cell_result(rec, r, out, a.out, settings, meas)
    return rec


def suite_cell_result(rec, r, out, root, settings, meas):
    """Fill the suite cell REC from the offline_run() result R (run into OUT): exit, ATEs (REAL_KEYS), status "ok",
    "not applicable" (offline_run refused the measurements as of a type the estimator does not model and exited
    non-zero), "diverged" (offline_run wrote the outputs and exited 1: the estimator lost the flight) or "failed"
    (with offline_run's message)."""
    rec.update(exit=r["exit"], wall_s=r["wall_s"], run_dir=os.path.relpath(out, root), settings=settings)
    metrics = r["metrics"]
    if metrics is None and os.path.exists(os.path.join(out, "metrics.json")):
        metrics = load_json(os.path.join(out, "metrics.json"))  # written even when the run has no result
    refused = ((metrics or {}).get("rejected_inputs") or {}).get("range_type_unsupported", 0)
    if metrics is not None:
        rec.update({k: metrics.get(k) for k in REAL_KEYS})
        rec["rejected_inputs"] = metrics.get("rejected_inputs")
    if r["exit"] == 0 and rec["ate_smoothed_m"] is not None:
        rec["status"] = "ok"
    elif r["exit"] != 0 and refused > 0:
        rec.update({k: None for k in REAL_KEYS})  # the IMU alone, not a result (offline_run says so by its exit)
        rec.update(status="not applicable", note="%s does not model %s: %d measurements refused (%s)" % (
            rec["estimator"], meas.upper(), refused,
            r["stderr"].strip().splitlines()[-1] if r["stderr"].strip() else "no message"))
    elif r["exit"] != 0 and " diverged: " in r["stderr"]:
        # A result of its own (offline_run wrote the outputs and said so): the estimator lost the flight.
        rec.update({k: None for k in REAL_KEYS})
        rec.update(status="diverged", note=r["stderr"].strip().splitlines()[-1][:300])
    else:
        rec.update({k: None for k in REAL_KEYS})
        why = r["stderr"].strip().replace("\n", " ")[:300] or "exit %d" % r["exit"]
        if r["exit"] == 0:  # ran to the end but gave no ATE (e.g. a filter that diverged)
            why = "no ATE; rejected inputs: %s" % ", ".join("%s %d" % kv for kv in sorted(
                ((metrics or {}).get("rejected_inputs") or {}).items()))
        rec.update(status="failed", note=why)


# A run whose smoothed ATE exceeds this has diverged (offline_run exits 1 beyond a 1 km error; the summary counts
# anything beyond a room-size error) [m].
REAL_DIVERGED_M = 1.0


def real_summary(cells):
    """Per estimator, over the flights without bias handling (bias "none"): flights, with a result, diverged
    (failed, or smoothed ATE over REAL_DIVERGED_M), and the median / maximum smoothed and online ATE of those with
    a result."""
    out = {}
    for e in sorted({c["estimator"] for c in cells}):
        cs = [c for c in cells if c["estimator"] == e and c["bias"] == "none" and c["status"] != "not applicable"]
        ok = [c for c in cs if c["status"] == "ok"]
        div = [c["flight"] for c in cs if c["status"] in ("failed", "diverged") or
               (c["ate_smoothed_m"] or 0.0) > REAL_DIVERGED_M]
        row = {"flights": len(cs), "with_result": len(ok), "diverged": div}
        for k in ("ate_smoothed_m", "ate_online_m"):
            v = sorted(c[k] for c in ok if c[k] is not None)
            row[k] = {"median": statistics.median(v) if v else None, "max": v[-1] if v else None}
        out[e] = row
    return out


def real_report(a, res):
    md = ["# Real UWB flights (UTIL)", "",
          "Command: `%s`" % res["command"], "",
          "Data: %s (%s). Each cell is `scripts/offline_run --data FLIGHT --config CONFIG --estimator E` (runs/"
          "FLIGHT/E_BIAS/); bias *calibrated*: `--bs-file` of `scripts/calibrate_uwb --data %s` (calibration/"
          "bias.yaml); *online*: `--set range_bias_model=constant` on the raw ranges. Multilateration runs at 10 Hz "
          "epochs (%s). ATE unaligned, airborne part, from offline_run's metrics.json; docs/util_uwb.md." % (
              res["util_dir"], "whole flights" if not res["duration_s"] else "first %g s" % res["duration_s"],
              REAL_CALIBRATION_LOG, ", ".join("%s=%s" % kv for kv in REAL_MULTILATERATION.items())), "",
          "| flight | measurements | estimator | bias | ATE smoothed [m] | ATE online [m] | ATE odometry [m] | exit | "
          "status |", "|---|---|---|---|---|---|---|---|---|"]
    for c in res["cells"]:
        status = c["status"] + (": " + c["note"] if c["note"] and c["status"] != "ok" else "")
        md.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            c["flight"], c["measurements"].upper(), c["estimator"], c["bias"], fmt(c["ate_smoothed_m"], 4),
            fmt(c["ate_online_m"], 4), fmt(c["ate_odometry_m"], 4), "-" if c["exit"] is None else c["exit"],
            status.replace("|", "/")))
    n = {s: sum(1 for c in res["cells"] if c["status"] == s) for s in ("ok", "not applicable", "diverged", "failed")}
    md += ["", "%d cells: %d ok, %d not applicable, %d diverged, %d failed." % (
        len(res["cells"]), n["ok"], n["not applicable"], n["diverged"], n["failed"]), ""]
    md += ["Per estimator, flights without bias handling (diverged: failed, or smoothed ATE over %g m):" % REAL_DIVERGED_M,
           "", "| estimator | flights | with a result | median smoothed [m] | max smoothed [m] | median online [m] | "
           "max online [m] | diverged |", "|---|---|---|---|---|---|---|---|"]
    for e, r in sorted(res.get("summary", {}).items()):
        md.append("| %s | %d | %d | %s | %s | %s | %s | %s |" % (
            e, r["flights"], r["with_result"], fmt(r["ate_smoothed_m"]["median"], 3), fmt(r["ate_smoothed_m"]["max"], 3),
            fmt(r["ate_online_m"]["median"], 3), fmt(r["ate_online_m"]["max"], 3), ", ".join(r["diverged"]) or "none"))
    md += ["", "![ATE](figures/real_ate.png)"]
    return md


def cells_figure(path, cells, labels, title):
    """A bar chart of the smoothed / online / odometry ATE of CELLS (those with a result), LABELS[i] under cell i."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(max(6, 0.7 * len(cells) + 2), 4.2))
    w = 0.27
    for j, (k, label) in enumerate(zip(REAL_KEYS, ("smoothed", "online", "odometry"))):
        ys = [c[k] if c[k] is not None else float("nan") for c in cells]
        ax.bar([i + (j - 1) * w for i in range(len(cells))], ys, w, label=label)
    ax.set_xticks(range(len(cells)))
    ax.set_xticklabels(labels, fontsize=7)
    ax.set_ylabel("ATE [m]")
    ax.set_title(title, fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def real_figure(a, res):
    """figures/real_ate.png: smoothed / online / odometry ATE of every cell with a result, diverged or failed (those
    have no bar and are labelled DIVERGED / FAILED)."""
    cells = [c for c in res["cells"] if c["status"] in ("ok", "diverged", "failed")]
    cells_figure(os.path.join(a.out, "figures", "real_ate.png"), cells,
                 ["%s\n%s %s%s" % (c["flight"].replace("pilot", "p")[:14], c["estimator"][:8], c["bias"],
                                    "\n" + c["status"].upper() if c["status"] != "ok" else "") for c in cells],
                 "UTIL real UWB flights (%s)" % ("whole flights" if not res["duration_s"] else
                                                 "first %g s" % res["duration_s"]))


def cmd_real(a):
    """The UTIL flights x estimators x bias handling: OUT/report.md, OUT/results.json, OUT/figures/real_ate.png.
    Exit 1 without the data, 3 when some cell failed (the outputs are still written)."""
    a.util_dir = a.util_dir or util_uwb_dir()
    if not a.util_dir:
        raise SweepError("no UTIL UWB data (docs/util_uwb.md): set TIL_UTIL_UWB_DIR or --util-dir, or put it at "
                         "../shared/data/util_uwb beside the source tree")
    if not os.path.exists(os.path.join(a.util_dir, REAL_CALIBRATION_LOG, "imu.csv")):
        raise SweepError("the UTIL folder %s lacks %s" % (a.util_dir, REAL_CALIBRATION_LOG))
    flights = real_flights(a.util_dir)
    if not flights:
        raise SweepError("the UTIL folder %s has no flight folder (imu.csv, anchors.csv, twr.csv or tdoa.csv)" % a.util_dir)
    ests = a.estimators.split(",")
    unknown = [e for e in ests if e not in REAL_ESTIMATORS]
    if unknown:
        raise SweepError("unknown estimator(s) %s (of %s)" % (",".join(unknown), ",".join(REAL_ESTIMATORS)))
    os.makedirs(os.path.join(a.out, "calibration"), exist_ok=True)
    bias_file = os.path.join(a.out, "calibration", "bias.yaml")
    cal_report = os.path.join(a.out, "calibration", "calibration.json")
    p = subprocess.run([tool("calibrate_uwb"), "--data", os.path.join(a.util_dir, REAL_CALIBRATION_LOG),
                        "--out", bias_file, "--report", cal_report], stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, universal_newlines=True)
    if p.returncode != 0:
        raise SweepError("calibrate_uwb failed (exit %d): %s" % (p.returncode, p.stderr.strip()[-1000:]))
    tool("offline_run")
    res = {"suite": "real", "command": a.report_command or "tools/sweep.py real " + " ".join(sys.argv[2:]),
           "util_dir": a.util_dir, "duration_s": a.duration, "estimators": ests,
           "calibration": {"log": REAL_CALIBRATION_LOG, "bias_file": os.path.relpath(bias_file, a.out),
                           "range_bias": load_json(cal_report).get("range_bias")},
           "cells": []}
    cells = [(f, m, c, e, b) for f, m, c, biases in flights for b in biases for e in ests]
    for f, m, c, e, b in cells:
        rec = real_cell(a, f, m, c, e, b, bias_file)
        res["cells"].append(rec)
        print("[%d/%d] %-18s %-16s bias %-10s %-14s ATE %s / %s / %s m" % (
            len(res["cells"]), len(cells), f, e, b, rec["status"], fmt(rec["ate_smoothed_m"], 4),
            fmt(rec["ate_online_m"], 4), fmt(rec["ate_odometry_m"], 4)), flush=True)
    res["summary"] = real_summary(res["cells"])
    with open(os.path.join(a.out, "results.json"), "w") as fh:
        json.dump(res, fh, indent=1)
    rc = 3 if any(c["status"] == "failed" for c in res["cells"]) else 0
    try:
        real_figure(a, res)
    except ImportError:
        print("sweep.py real: error: matplotlib missing (python3-matplotlib, scripts/install_deps): no figure",
              file=sys.stderr)
        rc = rc or 1
    md = real_report(a, res)
    with open(os.path.join(a.out, "report.md"), "w") as fh:
        fh.write("\n".join(md) + "\n")
    print("\n".join(md))
    print("written: %s/report.md, results.json, figures/real_ate.png" % a.out)
    return rc


# ---- nlos: the radio layer's NLOS scenarios x robust kernels x estimators ---------------------------------------

NLOS_SCENARIOS = ["inh_mixed_office_%dmhz" % b for b in (100, 200, 400)] + ["inf_dh_%dmhz" % b for b in (100, 200, 400)]
NLOS_KERNELS = ["none", "huber", "cauchy"]  # range_robust_kernel of the graph (backend/robust_kernel.h)


def nlos_detection_of(run_dir):
    """The graph's NLOS flags against the signal layer's LOS truth (metrics.json "nlos_detection", the final
    estimate; docs/measurement_models.md "NLOS detection"), or None when the run wrote none."""
    path = os.path.join(run_dir, "metrics.json")
    return (load_json(path) or {}).get("nlos_detection") if os.path.exists(path) else None


def cmd_nlos(a):
    """scripts/experiment --suite robust: every NLOS scenario (TOA ranges of the signal layer, --mode) x the graph
    with each robust kernel x the baselines (which have no robust kernel: one cell each). OUT/report.md,
    OUT/results.json, OUT/figures/robust_ate.png. Exit 1 without the data, 3 when some cell failed."""
    if not os.path.exists(a.data):
        raise SweepError("dataset folder %s does not exist (data/euroc_V1_01_easy: scripts/install_deps; or --data)" % a.data)
    scens, kernels, ests = a.scenarios.split(","), a.kernels.split(","), a.estimators.split(",")
    missing = [sc for sc in scens if not os.path.exists(os.path.join(ROOT, "config", "scenarios", sc + ".yaml"))]
    if missing:
        raise SweepError("no scenario file config/scenarios/%s.yaml" % ", ".join(missing))
    unknown = [e for e in ests if e not in REAL_ESTIMATORS]
    if unknown:
        raise SweepError("unknown estimator(s) %s (of %s)" % (",".join(unknown), ",".join(REAL_ESTIMATORS)))
    tool("offline_run")
    res = {"suite": "robust", "command": a.report_command or "tools/sweep.py nlos " + " ".join(sys.argv[2:]),
           "data": a.data, "bs_file": a.bs_file, "num_bs": a.num_bs, "mode": a.mode, "seed": a.seed,
           "duration_s": a.duration, "range_robust_threshold": a.threshold, "scenarios": scens,
           "kernels": kernels, "estimators": ests, "cells": []}
    todo = [(sc, e, k) for sc in scens for e in ests for k in (kernels if e == "graph" else ["-"])]
    for sc, e, k in todo:
        rec = {"scenario": sc, "estimator": e, "kernel": k, "status": None, "exit": None, "note": ""}
        rec.update({m: None for m in REAL_KEYS})
        settings = {"range_robust_kernel": k, "range_robust_threshold": a.threshold} if e == "graph" else {}
        out = os.path.join(a.out, "runs", sc, e + ("_" + k if e == "graph" else ""))
        r = offline_run(out, estimator=e, data=a.data, num_bs=a.num_bs, seed=a.seed, scenario=sc, mode=a.mode,
                        duration=a.duration, settings=settings, bs_file=a.bs_file)
        suite_cell_result(rec, r, out, a.out, settings, "toa")
        rec["nlos_detection"] = nlos_detection_of(out) if e == "graph" else None
        res["cells"].append(rec)
        print("[%d/%d] %-24s %-16s kernel %-7s %-14s ATE %s / %s / %s m" % (
            len(res["cells"]), len(todo), sc, e, k, rec["status"], fmt(rec["ate_smoothed_m"], 4),
            fmt(rec["ate_online_m"], 4), fmt(rec["ate_odometry_m"], 4)), flush=True)
    with open(os.path.join(a.out, "results.json"), "w") as fh:
        json.dump(res, fh, indent=1)
    rc = 3 if any(c["status"] == "failed" for c in res["cells"]) else 0
    ok = [c for c in res["cells"] if c["status"] == "ok"]
    try:
        cells_figure(os.path.join(a.out, "figures", "robust_ate.png"), ok,
                     ["%s\n%s %s" % (c["scenario"].replace("inh_mixed_office_", "InH ").replace("inf_dh_", "InF-DH "),
                                     c["estimator"][:8], "" if c["kernel"] == "-" else c["kernel"]) for c in ok],
                     "NLOS scenarios, %s mode, %d BSs, seed %d (%s)" % (
                         a.mode, a.num_bs, a.seed, "whole flight" if not a.duration else "first %g s" % a.duration))
    except ImportError:
        print("sweep.py nlos: error: matplotlib missing (python3-matplotlib, scripts/install_deps): no figure",
              file=sys.stderr)
        rc = rc or 1
    md = ["# NLOS scenarios x robust kernels x estimators", "", "Command: `%s`" % res["command"], "",
          "Data: %s (%s), %d BSs of %s, TOA ranges of the signal layer (`--scenario S --mode %s`, seed %d; "
          "docs/radio.md). The graph with `--set range_robust_kernel=K --set range_robust_threshold=%g`; the "
          "baselines have no robust kernel (their own gates). ATE unaligned, from offline_run's metrics.json." % (
              a.data, "whole flight" if not a.duration else "first %g s" % a.duration, a.num_bs,
              os.path.relpath(a.bs_file, ROOT), a.mode, a.seed, a.threshold), "",
          "NLOS precision / recall: the graph's flags (gate or robust kernel, at the final estimate) against the "
          "signal layer's LOS truth (metrics.json `nlos_detection`); n/a for the baselines and where not defined.", "",
          "| scenario | estimator | kernel | ATE smoothed [m] | ATE online [m] | ATE odometry [m] | NLOS precision | "
          "NLOS recall | exit | status |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for c in res["cells"]:
        nd = c.get("nlos_detection") or {}
        md.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            c["scenario"], c["estimator"], c["kernel"], fmt(c["ate_smoothed_m"], 4), fmt(c["ate_online_m"], 4),
            fmt(c["ate_odometry_m"], 4), fmt(nd.get("precision"), 3), fmt(nd.get("recall"), 3),
            "-" if c["exit"] is None else c["exit"],
            (c["status"] + (": " + c["note"] if c["note"] else "")).replace("|", "/")))
    n = {st: sum(1 for c in res["cells"] if c["status"] == st) for st in ("ok", "not applicable", "diverged", "failed")}
    md += ["", "%d cells: %d ok, %d not applicable, %d diverged, %d failed." % (
        len(res["cells"]), n["ok"], n["not applicable"], n["diverged"], n["failed"]), "", "![ATE](figures/robust_ate.png)"]
    with open(os.path.join(a.out, "report.md"), "w") as fh:
        fh.write("\n".join(md) + "\n")
    print("\n".join(md))
    print("written: %s/report.md, results.json, figures/robust_ate.png" % a.out)
    return rc


# ---- Command line -----------------------------------------------------------------------------------------------

def parser():
    raw = argparse.RawDescriptionHelpFormatter
    ap = argparse.ArgumentParser(prog="sweep.py", description=__doc__, formatter_class=raw)
    sub = ap.add_subparsers(dest="command", metavar="SUBCOMMAND")
    sub.required = True

    p = sub.add_parser("gaussian", formatter_class=raw, help="BS counts x Gaussian range sigmas (graph, optionally GTSAM)",
                       description="Run offline_run over BS counts x Gaussian range sigmas and print a Markdown table "
                       "of the smoothed ATE (unaligned), online ATE, per-axis RMSE and update timing. With --gtsam, "
                       "GTSAM 4.3 iSAM2 also solves each cell's dumped problem (the very same measurements; "
                       "Cholesky, or QR where Cholesky throws) and its ATE is added.")
    p.add_argument("--data", default=DEFAULT_DATA)
    p.add_argument("--bs-file", default=DEFAULT_BS_FILE, help="deployment file; --num-bs K uses its first K stations "
                   "(default: config/base_stations.yaml)")
    p.add_argument("--num-bs", type=int, nargs="+", default=[2, 3, 4, 5])
    p.add_argument("--sigma", type=float, nargs="+", default=[0.70, 0.35, 0.18])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", required=True)
    p.add_argument("--gtsam", action="store_true", help="also run GTSAM iSAM2 on each cell's problem")
    p.set_defaults(func=cmd_gaussian)

    p = sub.add_parser("robust", formatter_class=raw, help="outlier protection settings x range sources, clean and faulted",
                       description="offline_run on V1_01 (5 BSs, seed 1) for each outlier protection setting (robust "
                       "kernel none / huber / cauchy at 3 sigma, with and without the 4-sigma innovation gate) and each "
                       "range source (Gaussian 0.18 m, mmMAGIC paper and refined, 3GPP paper, Industrial paper), clean "
                       "and with --fault (default: 20 %% of the ranges 2-20 m long). Writes OUT/robust.md.")
    p.add_argument("--data", default=DEFAULT_DATA)
    p.add_argument("--bs-file", default=DEFAULT_BS_FILE)
    p.add_argument("--num-bs", type=int, default=5)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--fault", default="outliers=0.2:2:20")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_robust)

    p = sub.add_parser("tune", formatter_class=raw, help="noise-parameter grids of the baselines (synthetic flight)",
                       description="Noise-parameter sweep of the baselines on the synthetic flight (never on V1_01). "
                       "For each baseline and each setting of its grid, runs offline_run --estimator NAME on the "
                       "embedded synthetic flight (each seed a different flight and range draw) with 5 BSs and "
                       "mmMAGIC TOA ranges (paper mode), and records ATE (unaligned), online ATE and the time per "
                       "update. Writes OUT/tuning.json (every run) and OUT/tuning.md (one table per estimator, "
                       "sorted by mean ATE). pf: the default rao_blackwellized model; pf_sir: model=sir.")
    p.add_argument("--out", required=True)
    p.add_argument("--seeds", default="1,2")
    p.add_argument("--estimators", default="pf,eskf,multilateration", help="of " + ",".join(TUNE_GRIDS))
    p.add_argument("--duration", type=float, default=0.0, help="seconds of flight (0: all 90 s)")
    p.add_argument("--quick", action="store_true", help="tiny grids, 20 s of flight (for tests)")
    p.add_argument("--imu-noise-scales", default="1",
                   help="comma list: each setting also runs on flights whose IMU noise and bias random walks are "
                   "this many times the ADIS16448 densities (a real airframe's vibration); ATE mean over all")
    p.add_argument("--grid", default="", help='JSON object replacing the grid of every estimator swept, e.g. '
                   '\'{"particles": [1000], "gyro_noise": [0.05, 0.1]}\' (a refinement around a first sweep\'s best)')
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("compare", formatter_class=raw, help="every estimator on the paper's configurations",
                       description="Every estimator (graph, gtsam, eskf, pf, multilateration) on the paper's 12 "
                       "configurations (3 scenarios x 2..5 BSs) x 2 TOA modes (paper, refined) x seeds 1..N, each "
                       "run offline_run --estimator NAME; CPU time and peak memory from wait4() on the run (gtsam: "
                       "the GTSAM Python process alone, from its metrics.json). Writes OUT/baselines.json, "
                       "OUT/baselines.md and OUT/baselines_ate.png (docs/baselines.md).")
    p.add_argument("--data", default=DEFAULT_DATA)
    p.add_argument("--bs-file", default=DEFAULT_BS_FILE, help="deployment file; --num-bs K uses its first K stations "
                   "(default: config/base_stations.yaml)")
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--estimators", default=",".join(COMPARE_ESTIMATORS))
    p.add_argument("--quick", action="store_true", help="15 s of the synthetic flight, mmMAGIC 5 BSs paper mode, 1 seed")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("gtsam", formatter_class=raw, help="GTSAM iSAM2 on made problems (run with the .venv)",
                       description="For each (K, sigma) make a problem with tools/make_test_problem.py and solve it "
                       "with tools/gtsam_isam2.py for each factorisation, one process at a time; print a Markdown "
                       "summary (smoothed ATE, per-axis RMSE, online ATE, per-update timing, failures) and write it, "
                       "with every run's timing.json, under --work.")
    p.add_argument("--work", required=True, help="folder for problems, results and summary.md")
    p.add_argument("--num-bs", type=int, nargs="+", default=[2, 3, 4, 5])
    p.add_argument("--sigma", type=float, nargs="+", default=[0.70, 0.35, 0.18])
    p.add_argument("--factorization", nargs="+", default=["QR", "CHOLESKY"])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--duration", type=float, default=None)
    p.add_argument("--integration-sigma", type=float, default=None,
                   help="IMU integration sigma of the problems (default: make_test_problem.py's 1e-4)")
    p.add_argument("--euroc", default=None, help="EuRoC folder (default: make_test_problem.py's)")
    p.set_defaults(func=cmd_gtsam)

    p = sub.add_parser("bench-gtsam", formatter_class=raw, help="our smoother against GTSAM iSAM2 on one problem",
                       description="Runs offline_run (which also dumps its problem, docs/problem_format.md), then "
                       "tools/gtsam_isam2.py on that dump, and prints and writes both solvers' per-update timing "
                       "(update + estimate read), final ATE and the ratios ours / GTSAM into OUT/bench.json. If "
                       "GTSAM's default Cholesky iSAM2 throws, the QR variant is run and the report says so.")
    p.add_argument("--data", default=DEFAULT_DATA,
                   help="EuRoC ASL folder (default: $TIL_EUROC_DIR or data/euroc_V1_01_easy)")
    p.add_argument("--bs-file", default=DEFAULT_BS_FILE, help="deployment file; --num-bs K uses its first K stations "
                   "(default: config/base_stations.yaml)")
    p.add_argument("--num-bs", type=int, default=5)
    p.add_argument("--range-sigma", type=float, default=0.18)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--duration", type=float, default=0.0, help="seconds of flight (0: all)")
    p.add_argument("--cases", nargs="+", metavar="CASE",
                   help="graphs to measure (default: white): " + ", ".join(
                       "%s (%s ranges%s)" % (k, m, "".join(", %s=%s" % kv for kv in s.items()))
                       for k, (s, m) in BENCH_CASES.items()) + ". One case writes OUT/bench.json; several write "
                   "OUT/CASE/bench.json each and OUT/summary.json, OUT/summary.md (median ratios against the target "
                   "%.1f)" % BENCH_TARGET_RATIO)
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="an estimator setting for every case (offline_run --set; repeatable), e.g. range_bias_walk=0.01")
    p.add_argument("--custom-ranges", action="store_true",
                   help="also solve each problem with GTSAM's TOA ranges as CustomFactor (Python callbacks) instead "
                   "of its native range factors: bench.json gtsam_custom_ranges, custom_ranges_slowdown (only "
                   "cases with TOA ranges; TDOA and pseudoranges are CustomFactors anyway)")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_bench_gtsam)

    p = sub.add_parser("real", formatter_class=raw, help="the real UWB flights (UTIL) x estimators x bias handling",
                       description="scripts/experiment --suite real: offline_run on every UTIL flight folder under "
                       "--util-dir (imu.csv, anchors.csv, twr.csv or tdoa.csv; not the static log), with the shipped "
                       "settings of its ranging kind (config/util_uwb.yaml, config/util_uwb_tdoa.yaml: the graph "
                       "self-initialises, no ground truth at run time), for each estimator; two-way-ranging flights "
                       "also with the per-anchor range bias calibrated from static_twr_log00 (calibrate_uwb) and "
                       "estimated online (range_bias_model=constant, graph only). The baselines start from the "
                       "ground truth with the static IMU densities. An estimator that cannot model the measurements "
                       "is recorded as not applicable. Reports each flight, and per estimator the median, the maximum "
                       "and the diverged flights. Writes OUT/report.md, OUT/results.json and OUT/figures/real_ate.png; "
                       "exit 1 without the data, 3 when a cell failed. docs/util_uwb.md.")
    p.add_argument("--util-dir", default=None, help="the UTIL folder (default: $TIL_UTIL_UWB_DIR, else "
                   "../shared/data/util_uwb beside the source tree)")
    p.add_argument("--estimators", default=",".join(REAL_ESTIMATORS))
    p.add_argument("--duration", type=float, default=0.0, help="seconds of each flight (offline_run --duration; 0: all)")
    p.add_argument("--report-command", default=None, help="the command line to quote in the report")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_real)

    p = sub.add_parser("nlos", formatter_class=raw, help="NLOS scenarios x robust kernels x estimators (EuRoC)",
                       description="scripts/experiment --suite robust: offline_run on a EuRoC flight with the TOA "
                       "ranges of the radio layer's NLOS scenarios (config/scenarios/inh_mixed_office_*, inf_dh_*; "
                       "docs/radio.md), the graph with each robust kernel (range_robust_kernel) and the baselines "
                       "(no robust kernel). Writes OUT/report.md, OUT/results.json and OUT/figures/robust_ate.png; "
                       "exit 1 without the data, 3 when a cell failed.")
    p.add_argument("--data", default=DEFAULT_DATA)
    p.add_argument("--bs-file", default=DEFAULT_BS_FILE)
    p.add_argument("--num-bs", type=int, default=5)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--mode", default="refined", choices=["paper", "refined"])
    p.add_argument("--scenarios", default=",".join(NLOS_SCENARIOS))
    p.add_argument("--kernels", default=",".join(NLOS_KERNELS), help="the graph's range_robust_kernel values")
    p.add_argument("--threshold", type=float, default=3.0, help="range_robust_threshold [sigmas]")
    p.add_argument("--estimators", default=",".join(REAL_ESTIMATORS))
    p.add_argument("--duration", type=float, default=0.0, help="seconds of flight (offline_run --duration; 0: all)")
    p.add_argument("--report-command", default=None, help="the command line to quote in the report")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_nlos)
    return ap


def main(argv=None):
    a = parser().parse_args(argv)
    try:
        rc = a.func(a)
    except SweepError as e:
        print("sweep.py %s: error: %s" % (a.command, e), file=sys.stderr)
        return 1
    except subprocess.CalledProcessError as e:
        print("sweep.py %s: error: %s" % (a.command, e), file=sys.stderr)
        return 1
    return rc or 0


if __name__ == "__main__":
    sys.exit(main())
