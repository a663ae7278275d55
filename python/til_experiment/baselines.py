"""Suites of the estimators and their settings on the paper's flight or the synthetic one: outliers (protection
settings x range sources, clean and faulted), gaussian (BS counts x Gaussian range sigmas), tune (noise-parameter
grids of the baselines) and compare (every estimator on the paper's configurations). Each run is one offline_run
cell (common.offline_cell)."""
import json
import os
import statistics
import sys

from .common import (DEFAULT_BS_FILE, DEFAULT_DATA, SCENARIOS, VENV_PY, ExperimentError, UsageError, check_run,
                     find_groundtruth, fmt, grid, mean, offline_cell, run_offline_cells, solve_gtsam,
                     tool)


class Outliers:
    """offline_run on V1_01 (5 BSs, seed 1) for each outlier protection setting (robust kernel none / huber / cauchy
    at 3 sigma, with and without the 4-sigma innovation gate) and each range source (Gaussian 0.18 m, mmMAGIC paper
    and refined, 3GPP paper, Industrial paper), clean and with --fault (default: 20 % of the ranges 2-20 m long).
    Writes OUT/robust.md."""
    PROTECTIONS = [("none", "none", 0), ("huber", "huber", 0), ("cauchy", "cauchy", 0), ("gate 4", "none", 4),
                   ("huber + gate 4", "huber", 4), ("huber + gate 6", "huber", 6)]
    SOURCES = [("Gaussian 0.18 m", None, None), ("mmMAGIC paper", "mmmagic_indoor_los", "paper"),
               ("mmMAGIC refined", "mmmagic_indoor_los", "refined"), ("3GPP paper", "3gpp_38901_indoor_los", "paper"),
               ("Industrial paper", "quadriga_industrial_los", "paper")]

    @staticmethod
    def add_arguments(p):
        p.add_argument("--data", default=DEFAULT_DATA)
        p.add_argument("--bs-file", default=DEFAULT_BS_FILE)
        p.add_argument("--num-bs", type=int, default=5)
        p.add_argument("--seed", type=int, default=1)
        p.add_argument("--fault", default="outliers=0.2:2:20")
        p.add_argument("--out", required=True)

    @classmethod
    def run(cls, a, eng, command):
        cells = []
        for label, scen, mode in cls.SOURCES:
            for fault in ["", a.fault]:
                for name, kernel, gate in cls.PROTECTIONS:
                    d = os.path.join(a.out, "%s_%s_%s" % (scen or "gaussian", mode or "", "fault" if fault else "clean"),
                                     name.replace(" ", "").replace("+", "_"))
                    cells.append(offline_cell(
                        "%s %s %s" % (label, fault or "clean", name), d, data=a.data, bs_file=a.bs_file,
                        num_bs=a.num_bs, seed=a.seed, scenario=scen, mode=mode,
                        range_sigma=None if scen else 0.18, extra=["--fault", fault] if fault else [],
                        settings={"range_robust_kernel": kernel, "range_robust_threshold": 3.0,
                                  "range_gate_sigmas": gate}, meta={"key": (label, fault, name)}))
        by = {}
        for c, r in zip(cells, run_offline_cells(cells, eng)):
            check_run(r)
            by[c.meta["key"]] = r["metrics"]
        md = ["| range source | protection | clean: ATE smoothed / online [m] | %s: ATE smoothed / online [m] | "
              "ratio to clean without protection (smoothed / online) |" % a.fault, "|---|---|---|---|---|"]
        for label, _, _ in cls.SOURCES:
            ref = by[(label, "", "none")]
            for name, _, _ in cls.PROTECTIONS:
                c, f = by[(label, "", name)], by[(label, a.fault, name)]
                md.append("| %s | %s | %.4f / %.4f | %.4f / %.4f | %.2f / %.2f |" % (
                    label, name, c["ate_smoothed_m"], c["ate_online_m"], f["ate_smoothed_m"], f["ate_online_m"],
                    f["ate_smoothed_m"] / ref["ate_smoothed_m"], f["ate_online_m"] / ref["ate_online_m"]))
        os.makedirs(a.out, exist_ok=True)
        with open(os.path.join(a.out, "robust.md"), "w") as fh:
            fh.write("\n".join(md) + "\n")
        print("\n".join(md))
        print("written: " + os.path.join(a.out, "robust.md"))


class Gaussian:
    """Run offline_run over BS counts x Gaussian range sigmas and print a Markdown table of the smoothed ATE
    (unaligned), online ATE, per-axis RMSE and update timing. With --gtsam, GTSAM 4.3 iSAM2 also solves each cell's
    dumped problem (the very same measurements; Cholesky, or QR where Cholesky throws) and its ATE is added."""

    @staticmethod
    def add_arguments(p):
        p.add_argument("--data", default=DEFAULT_DATA)
        p.add_argument("--bs-file", default=DEFAULT_BS_FILE, help="deployment file; --num-bs K uses its first K "
                       "stations (default: config/base_stations.yaml)")
        p.add_argument("--num-bs", type=int, nargs="+", default=[2, 3, 4, 5])
        p.add_argument("--sigma", type=float, nargs="+", default=[0.70, 0.35, 0.18])
        p.add_argument("--seed", type=int, default=1)
        p.add_argument("--out", required=True)
        p.add_argument("--gtsam", action="store_true", help="also run GTSAM iSAM2 on each cell's problem")

    @staticmethod
    def run(a, eng, command):
        gt_file = find_groundtruth(a.data) if a.gtsam else None
        cells = [offline_cell("bs%d_sigma%.2f" % (k, s), os.path.join(a.out, "bs%d_sigma%.2f" % (k, s)), data=a.data,
                              num_bs=k, range_sigma=s, seed=a.seed, bs_file=a.bs_file, meta={"k": k, "s": s})
                 for k in a.num_bs for s in a.sigma]
        rows = []
        for c, r in zip(cells, run_offline_cells(cells, eng)):
            check_run(r)
            g = solve_gtsam(os.path.join(c.out, "problem"), lambda f, d=c.out: os.path.join(d, "gtsam_" + f.lower()),
                            gt_file)[0] if a.gtsam else None
            rows.append((c.meta["k"], c.meta["s"], r["metrics"], g))
        head = "| BSs | sigma [m] | ATE smoothed [m] | E_x | E_y | E_z | ATE online [m] | median / max update [ms] |"
        if a.gtsam:
            head += " GTSAM ATE [m] | GTSAM online [m] | GTSAM median / max [ms] |"
        print(head)
        print("|" + "---|" * (head.count("|") - 1))
        nan = float("nan")
        for k, s, m, g in rows:
            e, t = m["rmse_xyz_smoothed_m"], m["timing_ms"]
            line = "| %d | %.2f | %.3f | %.3f | %.3f | %.3f | %.3f | %.2f / %.2f |" % (
                k, s, m["ate_smoothed_m"], e[0], e[1], e[2], m["ate_online_m"], t["median"], t["max"])
            if a.gtsam:
                fact = "" if g["factorization"] == "CHOLESKY" else " (QR: Cholesky threw)"
                line += " %.3f%s | %.3f | %.2f / %.2f |" % (
                    g.get("ate_m") if g.get("ate_m") is not None else nan, fact,
                    g.get("ate_online_m") if g.get("ate_online_m") is not None else nan,
                    g["median_ms"] or nan, g["max_ms"] or nan)
            print(line)


class Tune:
    """Noise-parameter sweep of the baselines on the synthetic flight (never on V1_01). For each baseline and each
    setting of its grid, runs offline_run --estimator NAME on the embedded synthetic flight (each seed a different
    flight and range draw) with 5 BSs and mmMAGIC TOA ranges (paper mode), and records ATE (unaligned), online ATE and
    the time per update. Writes OUT/tuning.json (every run) and OUT/tuning.md (one table per estimator, sorted by
    mean ATE). pf: the default rao_blackwellized model; pf_sir: model=sir."""
    GRIDS = {
        # The default model (rao_blackwellized); --estimators pf_sir sweeps the plain bootstrap filter.
        "pf": {"particles": [250, 1000, 2000], "gyro_noise": [0.005, 0.02, 0.05], "acc_noise": [0.1, 0.3, 1.0],
               "range_sigma_scale": [1.0, 2.0, 3.0]},
        "pf_sir": {"model": ["sir"], "particles": [500, 1000, 2000], "gyro_noise": [0.02, 0.05],
                   "acc_noise": [0.1, 0.3], "range_sigma_scale": [1.0, 2.0, 3.0]},
        "eskf": {"acc_noise_scale": [1, 3, 10, 30], "gyro_noise_scale": [1, 3, 10],
                 "range_sigma_scale": [1.0, 1.5, 2.0]},
        "multilateration": {"max_condition": [1e3, 1e4, 1e6], "max_chi2_per_dof": [0, 9, 25]},
    }
    QUICK = {
        "pf": {"particles": [300], "gyro_noise": [0.05], "range_sigma_scale": [2.0]},
        "pf_sir": {"model": ["sir"], "particles": [300], "gyro_noise": [0.05], "range_sigma_scale": [2.0]},
        "eskf": {"acc_noise_scale": [1, 10]},
        "multilateration": {"max_condition": [1e6]},
    }

    @classmethod
    def add_arguments(cls, p):
        p.add_argument("--out", required=True)
        p.add_argument("--seeds", default="1,2")
        p.add_argument("--estimators", default="pf,eskf,multilateration", help="of " + ",".join(cls.GRIDS))
        p.add_argument("--duration", type=float, default=0.0, help="seconds of flight (0: all 90 s)")
        p.add_argument("--quick", action="store_true", help="tiny grids, 20 s of flight (for tests)")
        p.add_argument("--imu-noise-scales", default="1",
                       help="comma list: each setting also runs on flights whose IMU noise and bias random walks are "
                       "this many times the ADIS16448 densities (a real airframe's vibration); ATE mean over all")
        p.add_argument("--grid", default="", help='JSON object replacing the grid of every estimator swept, e.g. '
                       '\'{"particles": [1000], "gyro_noise": [0.05, 0.1]}\' (a refinement around a first sweep\'s '
                       'best)')

    @classmethod
    def run(cls, a, eng, command):
        seeds = [int(s) for s in a.seeds.split(",")]
        scales = [float(s) for s in a.imu_noise_scales.split(",")]
        duration = 20.0 if a.quick and not a.duration else a.duration
        os.makedirs(a.out, exist_ok=True)
        md = ["# Baseline tuning sweep", "",
              "Synthetic flight (seeds %s; IMU noise x %s), 5 BSs, mmMAGIC TOA ranges (paper mode)%s; ATE unaligned "
              "[m]; mean over seeds and IMU noise scales (per run: scale-major, seed-minor)."
              % (a.seeds, a.imu_noise_scales, ", %g s" % duration if duration else ", 90 s"), ""]
        ests = a.estimators.split(",")
        axes_of = {}
        for est in ests:
            if not a.grid and est not in cls.GRIDS:
                raise UsageError("tune: no grid for estimator '%s' (known: %s)" % (est, ", ".join(cls.GRIDS)))
            axes = json.loads(a.grid) if a.grid else (cls.QUICK if a.quick else cls.GRIDS)[est]
            if est == "pf_sir" and a.grid:
                axes = dict({"model": ["sir"]}, **axes)
            axes_of[est] = axes
        cells = []
        for est in ests:
            for si, settings in enumerate(grid(axes_of[est])):
                for scale in scales:
                    for seed in seeds:
                        out = os.path.join(a.out, "runs", est, "_".join("%s%s" % kv for kv in settings.items()),
                                           "seed%d_imu%g" % (seed, scale))
                        cells.append(offline_cell(
                            "%s %s seed %d imu x%g" % (est, settings, seed, scale), out, estimator=est.split("_")[0],
                            scenario="mmmagic_indoor_los", mode="paper", num_bs=5, seed=seed, duration=duration,
                            settings=settings, extra=["--imu-noise-scale", str(scale)],
                            meta={"est": est, "si": si, "settings": settings}))
        runs = {}
        for c, r in zip(cells, run_offline_cells(cells, eng)):
            check_run(r)
            m = r["metrics"]
            runs.setdefault((c.meta["est"], c.meta["si"]), []).append(
                {"ate_m": m["ate_smoothed_m"], "ate_online_m": m["ate_online_m"], "mean_ms": m["timing_ms"]["mean"],
                 "p95_ms": m["timing_ms"]["p95"], "cpu_s": m["cpu_s"], "diagnostics": m.get("diagnostics", {})})
        results = {}
        for est in ests:
            keys = list(axes_of[est])
            rows = []
            for si, settings in enumerate(grid(axes_of[est])):
                per_seed = runs[(est, si)]
                ates = [r["ate_m"] for r in per_seed if r["ate_m"] is not None]
                rows.append({"settings": settings, "runs": per_seed,
                             "ate_mean_m": statistics.mean(ates) if ates else None,
                             "ate_online_mean_m": statistics.mean([r["ate_online_m"] for r in per_seed
                                                                   if r["ate_online_m"] is not None] or [float("nan")]),
                             "mean_ms": statistics.mean(r["mean_ms"] for r in per_seed),
                             "p95_ms": max(r["p95_ms"] for r in per_seed),
                             "cpu_s": statistics.mean(r["cpu_s"] for r in per_seed)})
            rows.sort(key=lambda r: float("inf") if r["ate_mean_m"] is None else r["ate_mean_m"])
            results[est] = rows
            md += ["## %s" % est, "", "| " + " | ".join(keys) + " | ATE mean [m] | per seed | online ATE [m] | "
                   "update mean [ms] | p95 [ms] | CPU per run [s] |", "|" + "---|" * (len(keys) + 6)]
            for r in rows:
                md.append("| " + " | ".join(str(r["settings"][k]) for k in keys) +
                          " | %s | %s | %.3f | %.3f | %.3f | %.2f |" % (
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


class Compare:
    """Every estimator (graph, gtsam, eskf, pf, multilateration) on the paper's 12 configurations (3 scenarios x 2..5
    BSs) x 2 TOA modes (paper, refined) x seeds 1..N, each run offline_run --estimator NAME; CPU time and peak memory
    from wait4() on the run (gtsam: the GTSAM Python process alone, from its metrics.json). Writes OUT/baselines.json,
    OUT/baselines.md and OUT/baselines_ate.png (docs/baselines.md)."""
    ESTIMATORS = ["graph", "gtsam", "eskf", "pf", "multilateration"]

    @classmethod
    def add_arguments(cls, p):
        p.add_argument("--data", default=DEFAULT_DATA)
        p.add_argument("--bs-file", default=DEFAULT_BS_FILE, help="deployment file; --num-bs K uses its first K "
                       "stations (default: config/base_stations.yaml)")
        p.add_argument("--seeds", type=int, default=2)
        p.add_argument("--estimators", default=",".join(cls.ESTIMATORS))
        p.add_argument("--quick", action="store_true",
                       help="15 s of the synthetic flight, mmMAGIC 5 BSs paper mode, 1 seed")
        p.add_argument("--out", required=True)

    @staticmethod
    def record(est, scen, nbs, mode, seed, r):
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
                    "num_updates": m["num_nodes"], "rejected": m["rejected_inputs"],
                    "diagnostics": m.get("diagnostics")})
        if est == "gtsam":  # the GTSAM Python process alone, as gtsam_isam2.py measured itself
            rec["cpu_s"], rec["max_rss_mb"] = m["cpu_s"], m["max_rss_kb"] / 1024.0
            rec["gtsam_factorization"] = m.get("gtsam_factorization")
        else:
            rec["cpu_s"], rec["max_rss_mb"] = r["cpu_s"], r["max_rss_mb"]
        return rec

    @classmethod
    def run(cls, a, eng, command):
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
        cells = []
        for scen, nbs in configs:
            for mode in modes:
                for seed in seeds:
                    for est in ests:
                        out = os.path.join(a.out, "runs", "%s_%dbs_%s_s%d" % (scen, nbs, mode, seed), est)
                        cells.append(offline_cell("%s %s %d BSs %s seed %d" % (est, scen, nbs, mode, seed), out,
                                                  estimator=est, data=data, num_bs=nbs, seed=seed, scenario=scen,
                                                  mode=mode, duration=duration, bs_file=a.bs_file,
                                                  meta=(est, scen, nbs, mode, seed)))
        runs = [cls.record(*c.meta, r) for c, r in zip(cells, run_offline_cells(cells, eng))]
        label = dict(SCENARIOS)
        md = ["# Estimators compared", "",
              "Data: %s; ranges: 5G NR TOA from the signal layer (paper and refined detector modes); seeds %s. ATE, "
              "E_z unaligned, final estimate of every epoch against the nearest ground-truth pose (20 ms); RPE at "
              "consecutive evaluated poses; update time per epoch/node; CPU and max RSS per whole run." % (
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
                est, fmt(s["ate_m"]), fmt(s["e_z_m"]), fmt(s["rpe_t_m"], 4), fmt(s["rpe_r_deg"]),
                fmt(s["ate_online_m"]), fmt(s["update_mean_ms"]), fmt(s["update_p95_ms"]), fmt(s["cpu_s"], 2),
                fmt(s["max_rss_mb"], 1), s["failed_runs"]))
        md += ["", "multilateration: position only (RPE_R n/a), 5 Hz fixes, no fix with fewer than 4 BSs (n/a). The "
               "ATE means average over the configurations each estimator produced output for."]
        with open(os.path.join(a.out, "baselines.json"), "w") as f:
            json.dump({"data": data, "seeds": seeds, "quick": a.quick, "runs": runs, "summary": summary}, f, indent=1)
        with open(os.path.join(a.out, "baselines.md"), "w") as f:
            f.write("\n".join(md) + "\n")
        try:
            from .common import matplotlib_pyplot
            plt = matplotlib_pyplot()
            fig, ax = plt.subplots(figsize=(max(6, 0.6 * len(rows)), 4))
            x = list(range(len(rows)))
            for j, est in enumerate(ests):
                ax.plot(x, [c[j] if c[j] is not None else float("nan") for _, c in rows], marker="o", label=est)
            ax.set_xticks(x)
            ax.set_xticklabels([r[0] for r in rows], rotation=70, fontsize=7)
            ax.set_yscale("log")
            ax.set_ylabel("ATE [m] (log)")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
            fig.tight_layout()
            fig.savefig(os.path.join(a.out, "baselines_ate.png"), dpi=120)
        except ExperimentError as e:
            print("compare_baselines: %s: no plot" % e, file=sys.stderr)
        print("\n".join(md))
        print("written: %s/baselines.md, baselines.json, baselines_ate.png" % a.out)
