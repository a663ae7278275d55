"""Suites of GTSAM iSAM2 (the project's .venv): gtsam (iSAM2 on problems made by make_test_problem.py, BS counts x
sigmas x factorisations) and bench-gtsam (our smoother against iSAM2 on one dumped problem). Timing suites: their
runs go one at a time, whatever --workers says, so that no run shares the cores with another."""
import json
import os
import subprocess
import sys

from .common import (DEFAULT_BS_FILE, DEFAULT_DATA, ROOT, VENV_PY, ExperimentError, check_run,
                     find_groundtruth, grid, load_json, offline_cell, parse_settings, run_offline_cells, solve_gtsam)

def _run_gtsam(a):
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



class Gtsam:
    """For each (K, sigma) make a problem with tools/make_test_problem.py and solve it with tools/gtsam_isam2.py for
    each factorisation, one process at a time; print a Markdown summary (smoothed ATE, per-axis RMSE, online ATE,
    per-update timing, failures) and write it, with every run's timing.json, under --work."""

    @staticmethod
    def add_arguments(p):
        p.add_argument("--work", required=True, help="folder for problems, results and summary.md")
        p.add_argument("--num-bs", type=int, nargs="+", default=[2, 3, 4, 5])
        p.add_argument("--sigma", type=float, nargs="+", default=[0.70, 0.35, 0.18])
        p.add_argument("--factorization", nargs="+", default=["QR", "CHOLESKY"])
        p.add_argument("--seed", type=int, default=1)
        p.add_argument("--duration", type=float, default=None)
        p.add_argument("--integration-sigma", type=float, default=None,
                       help="IMU integration sigma of the problems (default: make_test_problem.py's 1e-4)")
        p.add_argument("--euroc", default=None, help="EuRoC folder (default: make_test_problem.py's)")
    
    @staticmethod
    def run(a, eng, command):
        return _run_gtsam(a)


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


def bench_one(a, out, case, extra_settings, eng):
    """One bench-gtsam case into OUT: ours (with and without the work budget) and GTSAM on ours' dump."""
    os.makedirs(out, exist_ok=True)
    case_settings, mtype = BENCH_CASES[case]
    ours_dir = os.path.join(out, "ours")
    # The model GTSAM is given (the problem format has no robust kernel): plain Gaussian range factors.
    model = dict({"range_robust_kernel": "none"}, **case_settings)
    model.update(extra_settings)
    extra = ["--measurement-type", mtype]
    load0 = os.getloadavg()[0]
    # Ours, then the same run without the smoother's per-update work budget (a reference measured in this run),
    # one after the other.
    cells = [offline_cell("ours", ours_dir, data=a.data, bs_file=a.bs_file, num_bs=a.num_bs,
                          range_sigma=a.range_sigma, seed=a.seed, duration=a.duration, settings=model, extra=extra),
             offline_cell("ours, no work budget", os.path.join(out, "ours_no_budget"), data=a.data,
                          bs_file=a.bs_file, num_bs=a.num_bs, range_sigma=a.range_sigma, seed=a.seed,
                          duration=a.duration,
                          settings=dict(model, relinearize_max_depth=0, backsubstitute_max_groups=0), extra=extra)]
    r, rn = run_offline_cells(cells, eng)
    check_run(r)
    check_run(rn)
    ours, nob = r["metrics"], rn["metrics"]
    problem = os.path.join(ours_dir, "problem")
    if not os.path.exists(os.path.join(problem, "problem.json")):
        why = os.path.join(problem, "NOT_WRITTEN.txt")
        raise ExperimentError("%s: no problem was dumped%s" % (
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


def _run_bench(a, eng):
    cases = a.cases or ["white"]
    for c in cases:
        if c not in BENCH_CASES:
            raise ExperimentError("--cases: unknown case '%s' (known: %s)" % (c, ", ".join(BENCH_CASES)))
    extra = parse_settings(a.set)
    os.makedirs(a.out, exist_ok=True)
    if len(cases) == 1:  # OUT/bench.json, as before --cases
        res = bench_one(a, a.out, cases[0], extra, eng)
        print_bench(a, res, os.path.join(a.out, "bench.json"))
        return
    summary = {"data": a.data, "num_bs": a.num_bs, "range_sigma_m": a.range_sigma, "seed": a.seed,
               "target_median_ratio": BENCH_TARGET_RATIO, "cases": {}}
    for c in cases:
        res = bench_one(a, os.path.join(a.out, c), c, extra, eng)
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



class Bench:
    """Runs offline_run (which also dumps its problem, docs/problem_format.md), then tools/gtsam_isam2.py on that
    dump, and prints and writes both solvers' per-update timing (update + estimate read), final ATE and the ratios
    ours / GTSAM into OUT/bench.json. If GTSAM's default Cholesky iSAM2 throws, the QR variant is run and the report
    says so."""

    @staticmethod
    def add_arguments(p):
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
    
    @staticmethod
    def run(a, eng, command):
        return _run_bench(a, dict(eng, workers=1, scheduler=None, use_cache=False))  # fresh timings
