"""Suite "robust": offline_run on a EuRoC flight with the TOA ranges of the radio layer's NLOS scenarios
(config/scenarios/inh_mixed_office_*, inf_dh_*; docs/radio.md), the graph with each robust kernel
(range_robust_kernel) and the baselines (no robust kernel). Writes OUT/report.md, OUT/results.json and
OUT/figures/robust_ate.png; exit 1 without the data, 3 when a cell failed."""
import json
import os
import sys

from .common import (DEFAULT_BS_FILE, DEFAULT_DATA, REAL_ESTIMATORS, REAL_KEYS, ROOT, ExperimentError, cells_figure,
                     fmt, load_json, offline_cell, run_offline_cells, tool)
from .real import suite_cell_result


def add_arguments(p):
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
    p.add_argument("--out", required=True)


NLOS_SCENARIOS = ["inh_mixed_office_%dmhz" % b for b in (100, 200, 400)] + ["inf_dh_%dmhz" % b for b in (100, 200, 400)]
NLOS_KERNELS = ["none", "huber", "cauchy"]  # range_robust_kernel of the graph (backend/robust_kernel.h)


def nlos_detection_of(run_dir):
    """The graph's NLOS flags against the signal layer's LOS truth (metrics.json "nlos_detection", the final
    estimate; docs/measurement_models.md "NLOS detection"), or None when the run wrote none."""
    path = os.path.join(run_dir, "metrics.json")
    return (load_json(path) or {}).get("nlos_detection") if os.path.exists(path) else None


def run(a, eng, command):
    """scripts/experiment --suite robust: every NLOS scenario (TOA ranges of the signal layer, --mode) x the graph
    with each robust kernel x the baselines (which have no robust kernel: one cell each). OUT/report.md,
    OUT/results.json, OUT/figures/robust_ate.png. Exit 1 without the data, 3 when some cell failed."""
    if not os.path.exists(a.data):
        raise ExperimentError("dataset folder %s does not exist (data/euroc_V1_01_easy: scripts/install_deps; or --data)" % a.data)
    scens, kernels, ests = a.scenarios.split(","), a.kernels.split(","), a.estimators.split(",")
    missing = [sc for sc in scens if not os.path.exists(os.path.join(ROOT, "config", "scenarios", sc + ".yaml"))]
    if missing:
        raise ExperimentError("no scenario file config/scenarios/%s.yaml" % ", ".join(missing))
    unknown = [e for e in ests if e not in REAL_ESTIMATORS]
    if unknown:
        raise ExperimentError("unknown estimator(s) %s (of %s)" % (",".join(unknown), ",".join(REAL_ESTIMATORS)))
    tool("offline_run")
    res = {"suite": "robust", "command": command,
           "data": a.data, "bs_file": a.bs_file, "num_bs": a.num_bs, "mode": a.mode, "seed": a.seed,
           "duration_s": a.duration, "range_robust_threshold": a.threshold, "scenarios": scens,
           "kernels": kernels, "estimators": ests, "cells": []}
    todo = [(sc, e, k) for sc in scens for e in ests for k in (kernels if e == "graph" else ["-"])]
    cells = []
    for sc, e, k in todo:
        settings = {"range_robust_kernel": k, "range_robust_threshold": a.threshold} if e == "graph" else {}
        out = os.path.join(a.out, "runs", sc, e + ("_" + k if e == "graph" else ""))
        cells.append(offline_cell("%s %s kernel %s" % (sc, e, k), out, estimator=e, data=a.data, num_bs=a.num_bs,
                                  seed=a.seed, scenario=sc, mode=a.mode, duration=a.duration, settings=settings,
                                  bs_file=a.bs_file, ok_exits=(0, 1), meta=settings))
    for (sc, e, k), cell, r in zip(todo, cells, run_offline_cells(cells, eng)):
        rec = {"scenario": sc, "estimator": e, "kernel": k, "status": None, "exit": None, "note": ""}
        rec.update({m: None for m in REAL_KEYS})
        suite_cell_result(rec, r, cell.out, a.out, cell.meta, "toa")
        rec["nlos_detection"] = nlos_detection_of(cell.out) if e == "graph" else None
        res["cells"].append(rec)
        print("%-24s %-16s kernel %-7s %-14s ATE %s / %s / %s m" % (
            sc, e, k, rec["status"], fmt(rec["ate_smoothed_m"], 4), fmt(rec["ate_online_m"], 4),
            fmt(rec["ate_odometry_m"], 4)), flush=True)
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
    except ExperimentError as e:
        print("experiment robust: error: %s: no figure" % e, file=sys.stderr)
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


