"""Suite "paper": the paper's evaluation sweep on a EuRoC flight (3 scenarios x 2..5 BSs x TOA detection modes x
seeds). One cell per (scenario, mode, seed): the C++ paper_cell generates that cell's 5G TOA ranges once and runs
the estimator for every BS count on its stations' share (experiment/paper_cell.h). The suite then writes
DIR/results.json (one record per configuration, mode and seed, the paper's value beside ours; docs/experiment.md),
DIR/results.csv, DIR/errors.csv, DIR/trajectories/ (first seed), DIR/sweep.log, a timing run (one configuration
alone), the correlation profiles of Fig. 2, DIR/figures/*.png and DIR/report.md with summary.csv / summary.json /
table2.csv.
"""
import datetime
import os
import shutil
import time

from . import paper_plots, paper_report
from .common import DEFAULT_BS_FILE, DEFAULT_DATA, ROOT, ExperimentError, UsageError, fmt, parse_settings, tool, write_json, load_json
from .engine import Cell, default_workers, run_cells

PAPER_SCENARIOS = ["quadriga_industrial_los", "3gpp_38901_indoor_los", "mmmagic_indoor_los"]
RESULTS_CSV_HEAD = ("scenario,mode,num_bs,seed,ok,ate_m,ex_m,ey_m,ez_m,ate_aligned_m,median_m,max_m,rpe_t_m,rpe_r_deg,"
                    "rpe1s_t_m,rpe1s_r_deg,rot_rmse_deg,rot_roll_pitch_deg,rot_yaw_deg,ate_online_m,ex_online_m,"
                    "ey_online_m,ez_online_m,paper_ate_m,ratio_ate,target_ate_m,target_met,update_sum_s,"
                    "update_mean_ms,update_median_ms,update_p95_ms,update_max_ms,updates_damped,updates_failed")


def add_arguments(p):
    p.add_argument("--out", required=True, help="results folder (created; cells are cached in OUT/cells)")
    p.add_argument("--data", default=DEFAULT_DATA, help="EuRoC folder [data/euroc_V1_01_easy]")
    p.add_argument("--seeds", type=int, default=None, help="seeds 1..N [5] (--first-seed S: S..S+N-1)")
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--scenarios", default=None, help="[%s]" % ",".join(PAPER_SCENARIOS))
    p.add_argument("--bs", default=None, help="BS counts: the first K stations of --bs-file [2,3,4,5]")
    p.add_argument("--bs-file", default=DEFAULT_BS_FILE, help="deployment file [config/base_stations.yaml]")
    p.add_argument("--modes", default="paper,refined", help="TOA detection modes [paper,refined]")
    p.add_argument("--duration", type=float, default=None, help="use the first S seconds of the flight [all]")
    p.add_argument("--scenario-dir", default=os.path.join(ROOT, "config", "scenarios"))
    p.add_argument("--gate", type=float, default=0.0, help="innovation gate on the ranges [0: none, as the paper]")
    p.add_argument("--robust-kernel", default="none", choices=["none", "huber", "cauchy"],
                   help="on the range factors [none, as the paper]")
    p.add_argument("--robust-threshold", type=float, default=3.0, help="the kernel's threshold in sigmas [3]")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="an estimator setting (EstimatorParams keys; repeatable)")
    p.add_argument("--timing-run", default="mmmagic_indoor_los/paper/5",
                   help="SCENARIO/MODE/K timed alone after the sweep, or none [mmmagic_indoor_los/paper/5]")
    p.add_argument("--quick", action="store_true", help="reduced set for tests: 1 seed, 5 BSs, mmMAGIC and 3GPP, 30 s")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def _ints(flag, s, lo=1):
    try:
        v = [int(x) for x in s.split(",") if x]
    except ValueError:
        raise UsageError("%s expects integers, got '%s'" % (flag, s))
    if not v or min(v) < lo:
        raise UsageError("%s expects integers >= %d, got '%s'" % (flag, lo, s))
    return v


def plan(a):
    """The grid of the command line A, with --quick's defaults: (scenarios, bs counts, modes, seeds, duration)."""
    scens = a.scenarios.split(",") if a.scenarios else (
        ["3gpp_38901_indoor_los", "mmmagic_indoor_los"] if a.quick else list(PAPER_SCENARIOS))
    for s in scens:
        if s not in PAPER_SCENARIOS:
            raise UsageError("--scenarios: unknown scenario '%s' (of %s)" % (s, ",".join(PAPER_SCENARIOS)))
    bs = _ints("--bs", a.bs) if a.bs else ([5] if a.quick else [2, 3, 4, 5])
    modes = [m for m in a.modes.split(",") if m]
    for m in modes:
        if m not in ("paper", "refined"):
            raise UsageError("--modes: expected paper and/or refined, got '%s'" % m)
    n = a.seeds if a.seeds is not None else (1 if a.quick else 5)
    if n < 1:
        raise UsageError("--seeds expects a positive count")
    seeds = list(range(a.first_seed, a.first_seed + n))
    duration = a.duration if a.duration is not None else (30.0 if a.quick else 0.0)
    if duration < 0 or (a.duration is not None and not a.duration > 0):
        raise UsageError("--duration expects positive seconds")
    if not scens or not modes:
        raise UsageError("empty --scenarios or --modes")
    parse_settings(a.set)  # UsageError on a malformed one
    return scens, bs, modes, seeds, duration


def cell_of(a, out, scenario, mode, seed, bs, duration):
    cmd = [tool("paper_cell"), "--data", os.path.abspath(a.data), "--scenario", scenario, "--mode", mode,
           "--seed", seed, "--bs", ",".join(map(str, bs)), "--bs-file", os.path.abspath(a.bs_file),
           "--scenario-dir", os.path.abspath(a.scenario_dir), "--gate", repr(a.gate),
           "--robust-kernel", a.robust_kernel, "--robust-threshold", repr(a.robust_threshold), "--out", out]
    if duration:
        cmd += ["--duration", repr(duration)]
    for kv in a.set:
        cmd += ["--set", kv]
    return Cell("%s_%s_s%d" % (scenario, mode, seed), out, [cmd], ok_exits=(0, 3),
                deps=[tool("paper_cell"), os.path.join(ROOT, "config")],
                meta={"scenario": scenario, "mode": mode, "seed": seed})


def csv_cell(v):
    """A number of results.csv: 9 significant digits, empty for none (as C's %.9g)."""
    return "" if v is None else "%.9g" % v


def results_csv_line(r):
    head = "%s,%s,%d,%d,%d" % (r["scenario"], r["mode"], r["num_bs"], r["seed"], 1 if r["ok"] else 0)
    if not r["ok"]:
        return head + "," * 29
    s, o = r["smoothed"], r["online"]
    p = r.get("paper") or {}
    pa = p.get("ate_m")
    ratio = s["ate_m"] / pa if (pa is not None and s["ate_m"] is not None) else None
    tgt = r.get("target_ate_m")
    vals = [s["ate_m"], *s["rmse_xyz_m"], s["ate_aligned_m"], s["median_m"], s["max_m"],
            s["rpe_consecutive"]["trans_m"], s["rpe_consecutive"]["rot_deg"], s["rpe_1s"]["trans_m"],
            s["rpe_1s"]["rot_deg"], s["rot_rmse_deg"], s["rot_rmse_roll_pitch_deg"], s["rot_rmse_yaw_deg"],
            o["ate_m"], *o["rmse_xyz_m"], pa, ratio, tgt]
    t = r["timing"]
    met = "" if tgt is None else ("1" if s["ate_m"] <= tgt else "0")
    return (head + "," + ",".join(csv_cell(v) for v in vals) + "," + met + "," +
            ",".join(csv_cell(t[k]) for k in ("sum_s", "mean_ms", "median_ms", "p95_ms", "max_ms")) +
            ",%d,%d" % (r["updates_damped"], r["updates_failed"]))


def progress_line(done, total, r, elapsed):
    if r["ok"]:
        return ("[%3d/%d] %-24s %-7s %d BSs seed %d: ATE %s m (online %s), RPE %s m %s deg, %.1f s run, "
                "%.0f s elapsed" % (done, total, r["scenario"], r["mode"], r["num_bs"], r["seed"],
                                    fmt(r["smoothed"]["ate_m"], 4), fmt(r["online"]["ate_m"], 4),
                                    fmt(r["smoothed"]["rpe_consecutive"]["trans_m"], 4),
                                    fmt(r["smoothed"]["rpe_consecutive"]["rot_deg"], 3), r["wall_s"], elapsed))
    return "[%3d/%d] %s_%s_%dbs_s%d: FAILED: %s" % (done, total, r["scenario"], r["mode"], r["num_bs"], r["seed"],
                                                   r.get("error", ""))


def run(a, eng, command):
    scens, bs, modes, seeds, duration = plan(a)
    timing = None
    if a.timing_run != "none":
        parts = a.timing_run.split("/")
        try:
            timing = (parts[0], parts[1], int(parts[2]))
        except (IndexError, ValueError):
            timing = None
        if timing is None or len(parts) != 3 or timing[0] not in PAPER_SCENARIOS or \
                timing[1] not in ("paper", "refined") or timing[2] < 1:
            raise UsageError("--timing-run expects SCENARIO/MODE/K or none, got '%s'" % a.timing_run)
    if not os.path.exists(a.data):
        raise ExperimentError("dataset folder %s does not exist" % a.data)
    try:
        os.makedirs(os.path.join(a.out, "trajectories"), exist_ok=True)
        with open(os.path.join(a.out, ".write_test"), "w"):
            pass
        os.remove(os.path.join(a.out, ".write_test"))
    except OSError as e:
        raise ExperimentError("the results folder %s cannot be written: %s" % (a.out, e))
    cells = [cell_of(a, os.path.join(a.out, "cells", "%s_%s_s%d" % (s, m, seed)), s, m, seed, bs, duration)
             for s in scens for m in modes for seed in seeds]
    nruns = len(cells) * len(bs)
    log = open(os.path.join(a.out, "sweep.log"), "w")
    where = ("the Dask cluster at %s" % eng["scheduler"]) if eng.get("scheduler") else \
        "%d local workers" % min(eng.get("workers") or default_workers(), len(cells))
    if not a.quiet:
        print("experiment: %d runs (%d scenarios x %d BS counts x %d modes x %d seeds) in %d cells on %s (%s), %s" % (
            nruns, len(scens), len(bs), len(modes), len(seeds), len(cells), a.data,
            "%.1f s stretch" % duration if duration else "whole flight", where), flush=True)
    load_start = open("/proc/loadavg").read().strip()
    t0 = time.time()
    runs_done = [0]

    def progress(done, total, cell, res):
        el = time.time() - t0
        recs = _records(res) if res["exit"] in (0, 3) else None
        if recs is None:
            line = "[cell %d/%d] %s: FAILED (exit %d): %s" % (done, total, cell.name, res["exit"], res["stderr"])
            log.write(line + "\n")
            if not a.quiet:
                print(line, flush=True)
            return
        for r in recs["records"]:
            runs_done[0] += 1
            line = progress_line(runs_done[0], nruns, r, el) + (" (cached)" if res.get("cached") else "")
            log.write(line + "\n")
            if not a.quiet:
                print(line, flush=True)

    results = run_cells(cells, progress=progress, **eng)
    wall = time.time() - t0
    bad = [(c, r) for c, r in zip(cells, results) if r["exit"] not in (0, 3)]
    if bad:
        log.close()
        raise ExperimentError("%d of %d cells failed; first: %s (exit %d): %s" % (
            len(bad), len(cells), bad[0][0].name, bad[0][1]["exit"], bad[0][1]["stderr"]))
    docs = {c.name: _records(r) for c, r in zip(cells, results)}
    # The records in the grid's order: scenarios > BS counts > modes > seeds.
    records = []
    for s in scens:
        for k in bs:
            for m in modes:
                for seed in seeds:
                    cname = "%s_%s_s%d" % (s, m, seed)
                    rec = next(r for r in docs[cname]["records"] if r["num_bs"] == k)
                    records.append(rec)
    first = docs[cells[0].name]
    timing_rec = None
    if timing:
        tdir = os.path.join(a.out, "cells", "timing_%s_%s_%dbs_s%d" % (timing[0], timing[1], timing[2], seeds[0]))
        if not a.quiet:
            print("experiment: timing run %s_%s_%dbs_s%d alone on one worker" % (timing[0], timing[1], timing[2],
                                                                                seeds[0]), flush=True)
        tc = cell_of(a, tdir, timing[0], timing[1], seeds[0], [timing[2]], duration)
        tr = run_cells([tc], workers=1, use_cache=eng.get("use_cache", True))[0]
        trec = _records(tr)["records"][0] if tr["exit"] in (0, 3) else None
        if trec is None or not trec["ok"]:
            raise ExperimentError("the timing run %s failed: %s" % (tc.name, (trec or {}).get("error", tr["stderr"])))
        timing_rec = {"scenario": timing[0], "mode": timing[1], "num_bs": timing[2], "seed": seeds[0], "threads": 1,
                      "timing": trec["timing"], "refine_ms": trec["refine_ms"], "ate_m": trec["smoothed"]["ate_m"],
                      "cached": bool(tr.get("cached"))}
    doc = {"generated": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
           "data": a.data, "scenario_dir": a.scenario_dir, "range_robust_kernel": a.robust_kernel,
           "range_robust_threshold": a.robust_threshold,
           "estimator_settings": dict(kv.split("=", 1) for kv in a.set), "duration_s": first["duration_s"],
           "quick": a.quick, "seeds": len(seeds), "first_seed": seeds[0],
           "threads": 1 if eng.get("scheduler") else min(eng.get("workers") or default_workers(), len(cells)),
           "scheduler": eng.get("scheduler"), "cells": len(cells),
           "cells_cached": sum(1 for r in results if r.get("cached")), "radio_serialized": False,
           "num_runs": len(records), "sweep_wall_s": wall, "sweep_cpu_s": sum(r["cpu_s"] for r in results),
           "loadavg_start": load_start, "loadavg_end": open("/proc/loadavg").read().strip(),
           "machine": first["machine"],
           "evaluation": {"association": "nearest", "max_dt_s": 0.02, "aligned": False,
                          "rpe_consecutive": "consecutive 10 Hz nodes", "rpe_1s": "1 s apart"},
           "paper_timing": first["paper_timing"], "command": command}
    if timing_rec:
        doc["timing_run"] = timing_rec
    doc["records"] = records
    write_json(os.path.join(a.out, "results.json"), doc)
    with open(os.path.join(a.out, "results.csv"), "w") as f:
        f.write(RESULTS_CSV_HEAD + "\n")
        for r in records:
            f.write(results_csv_line(r) + "\n")
    _errors_and_trajectories(a.out, cells, scens, bs, modes, seeds)
    failed = sum(1 for r in records if not r["ok"])
    line = "sweep: %d runs in %.1f s (%d cells, %d cached), %d failed" % (len(records), wall, len(cells),
                                                                         doc["cells_cached"], failed)
    log.write(line + "\n")
    log.close()
    if not a.quiet:
        print("experiment: " + line, flush=True)
    _profiles(a, duration)
    paper_plots.write_figures(a.out)
    paper_report.write_report(a.out, command)
    return 3 if failed else 0


def _records(res):
    return load_json(os.path.join(res["out"], "records.json"))


def _errors_and_trajectories(out, cells, scens, bs, modes, seeds):
    """errors.csv: every cell's lines in the grid's order; trajectories/: the first seed's runs."""
    by = {c.name: c.out for c in cells}
    rows = {}
    for name, d in by.items():
        with open(os.path.join(d, "errors.csv")) as f:
            next(f)
            for line in f:
                k = int(line.split(",", 3)[2])
                rows.setdefault((name, k), []).append(line)
    with open(os.path.join(out, "errors.csv"), "w") as f:
        f.write("scenario,mode,num_bs,seed,t_s,err_x_m,err_y_m,err_z_m,err_m\n")
        for s in scens:
            for k in bs:
                for m in modes:
                    for seed in seeds:
                        f.writelines(rows.get(("%s_%s_s%d" % (s, m, seed), k), []))
    tdir = os.path.join(out, "trajectories")
    for s in scens:
        for m in modes:
            for k in bs:
                src = os.path.join(by["%s_%s_s%d" % (s, m, seeds[0])], "trajectories", "%s_%s_%dbs.csv" % (s, m, k))
                if os.path.exists(src):
                    shutil.copyfile(src, os.path.join(tdir, os.path.basename(src)))


def _profiles(a, duration):
    """Fig. 2: one epoch's correlation profile (3GPP, BS1, 20 s after the start; 10 s in --quick), both modes."""
    pdir = os.path.join(a.out, "profiles")
    os.makedirs(pdir, exist_ok=True)
    scen = "3gpp_38901_indoor_los"
    cells = [Cell("profile_" + mode, os.path.join(pdir, "cell_" + mode),
                  [[tool("toa_generate"), "--data", os.path.abspath(a.data), "--scenario", scen, "--num-bs", "1",
                    "--mode", mode, "--dump-profile", "10" if a.quick else "20", "--profile-bs", "1",
                    "--profile-out", os.path.join(os.path.abspath(pdir), "cell_" + mode, "%s_%s.csv" % (scen, mode))]],
                  deps=[tool("toa_generate"), os.path.join(ROOT, "config")]) for mode in ("paper", "refined")]
    for c, r in zip(cells, run_cells(cells, workers=2)):
        if r["exit"] != 0:
            raise ExperimentError("toa_generate --dump-profile failed for %s: %s" % (c.name, r["stderr"]))
        name = "%s_%s.csv" % (scen, c.name[len("profile_"):])
        shutil.copyfile(os.path.join(c.out, name), os.path.join(pdir, name))
