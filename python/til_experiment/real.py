"""Suite "real": offline_run on every UTIL flight folder under --util-dir (imu.csv, anchors.csv, twr.csv or tdoa.csv;
not the static log), with the shipped settings of its ranging kind (config/util_uwb.yaml, config/util_uwb_tdoa.yaml:
the graph self-initialises, no ground truth at run time), for each estimator; two-way-ranging flights also with the
per-anchor range bias calibrated from static_twr_log00 (calibrate_uwb) and estimated online
(range_bias_model=constant, graph only). The baselines start from the ground truth with the static IMU densities. An
estimator that cannot model the measurements is recorded as not applicable. Reports each flight, and per estimator
the median, the maximum and the diverged flights. Writes OUT/report.md, OUT/results.json and
OUT/figures/real_ate.png; exit 1 without the data, 3 when a cell failed. docs/util_uwb.md."""
import json
import os
import statistics
import subprocess
import sys

from .common import (REAL_ESTIMATORS, REAL_KEYS, ROOT, ExperimentError, cells_figure, fmt, load_json, offline_cell,
                     parse_settings, run_offline_cells, tool)


def add_arguments(p):
    p.add_argument("--util-dir", default=None, help="the UTIL folder (default: $TIL_UTIL_UWB_DIR, else "
                   "../shared/data/util_uwb beside the source tree)")
    p.add_argument("--estimators", default=",".join(REAL_ESTIMATORS))
    p.add_argument("--duration", type=float, default=0.0, help="seconds of each flight (offline_run --duration; 0: all)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a setting for every graph run (offline_run --set; repeatable), e.g. smoother_window_s=5")
    p.add_argument("--out", required=True)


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


def util_uwb_dir():
    """The UTIL folder that the tests use (test/scripts/util_uwb_data.sh: $TIL_UTIL_UWB_DIR, ../shared/data/util_uwb
    beside the source tree or beside the main checkout of a worktree), or None."""
    p = subprocess.run(["bash", "-c", 'root=$0; source "$0/test/scripts/util_uwb_data.sh"; echo "$util_dir"', ROOT],
                       stdout=subprocess.PIPE, universal_newlines=True)
    return p.stdout.strip() or None


def real_cell(a, flight, meas, config, est, bias, bias_file):
    """One cell of the real suite: (its record, the offline_run cell on FLIGHT with ESTIMATOR and the bias handling,
    or None when it does not apply). The record's status (suite_cell_result) becomes "ok", "not applicable" (the
    estimator cannot use the flight's measurements or has no bias states: exit non-zero with offline_run's message,
    or not run), "diverged" or "failed"."""
    rec = {"flight": flight, "measurements": meas, "estimator": est, "bias": bias, "config": config,
           "status": None, "exit": None, "note": ""}
    rec.update({k: None for k in REAL_KEYS})
    if bias == "online" and est != "graph":
        rec.update(status="not applicable", note="range-bias states exist only in the graph")
        return rec, None
    settings = dict(REAL_MULTILATERATION) if est == "multilateration" else {}
    if est != "graph":
        # The baselines have no heading search and no self-initialised prior yet (docs/util_uwb.md): they start
        # from the ground truth at take-off, as before the shipped settings became self-initialising.
        # They also keep the static log's IMU densities: the ESKF diverges on const3_tdoa2_obs1 with the graph's
        # raised floor (0.1 m/s^2/sqrt(Hz)), and the online adaptation is the graph's.
        settings.update(init_mode="ground_truth", acc_noise_density=2.7e-3, gyro_noise_density=3.1e-4)
        rec["note"] = "initialised from the ground truth, static IMU densities"
    if est == "graph":
        settings.update(parse_settings(a.set))
    if bias == "online":
        settings["range_bias_model"] = "constant"
    out = os.path.join(a.out, "runs", flight, "%s_%s" % (est, bias))
    cell = offline_cell("%s %s bias %s" % (flight, est, bias), out, estimator=est,
                        data=os.path.join(a.util_dir, flight), num_bs=None, duration=a.duration, settings=settings,
                        extra=["--config", os.path.join(ROOT, config)],
                        bs_file=bias_file if bias == "calibrated" else None, ok_exits=(0, 1), meta=settings)
    return rec, cell


def suite_cell_result(rec, r, out, root, settings, meas):
    """Fill the suite cell REC from the offline_result() R (run into OUT): exit, ATEs (REAL_KEYS), status "ok",
    "not applicable" (offline_run refused the measurements as of a type the estimator does not model and exited
    non-zero), "diverged" (offline_run wrote the outputs and exited 1: the estimator lost the flight, or failed
    during the run) or "failed"
    (with offline_run's message)."""
    rec.update(exit=r["exit"], wall_s=r["wall_s"], run_dir=os.path.relpath(out, root), settings=settings)
    metrics = r["metrics"]
    if metrics is None and os.path.exists(os.path.join(out, "metrics.json")):
        metrics = load_json(os.path.join(out, "metrics.json"))  # written even when the run has no result
    refused = ((metrics or {}).get("rejected_inputs") or {}).get("range_type_unsupported", 0)
    if metrics is not None:
        rec.update({k: metrics.get(k) for k in REAL_KEYS})
        rec["rejected_inputs"] = metrics.get("rejected_inputs")
        # What the run cost: per update (the solver alone, and the whole step the online estimate waits for) and
        # the whole process against the flight it covered.
        rec["update_ms"] = metrics.get("timing_ms")
        rec["step_ms"] = metrics.get("step_timing_ms")
        rec["online_duration_s"] = metrics.get("online_duration_s")
        rec["realtime_factor"] = (metrics["online_duration_s"] / r["wall_s"]
                                  if metrics.get("online_duration_s") and r.get("wall_s") else None)
    if r["exit"] == 0 and rec["ate_smoothed_m"] is not None:
        rec["status"] = "ok"
    elif r["exit"] != 0 and refused > 0:
        rec.update({k: None for k in REAL_KEYS})  # the IMU alone, not a result (offline_run says so by its exit)
        rec.update(status="not applicable", note="%s does not model %s: %d measurements refused (%s)" % (
            rec["estimator"], meas.upper(), refused,
            r["stderr"].strip().splitlines()[-1] if r["stderr"].strip() else "no message"))
    elif r["exit"] != 0 and (" diverged: " in r["stderr"] or " time(s) during the run " in r["stderr"]):
        # A result of its own (offline_run wrote the outputs and said so): the estimator lost the flight, far away
        # or numerically (it failed during the run, e.g. a filter whose state became NaN).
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
    md += ["", "Time per flight, graph without bias handling: the whole offline_run process (loading, every update, "
           "the final refinement, the outputs) against the flight its online estimates cover, and per update the "
           "whole step (what the online estimate waits for: during the heading search every hypothesis' update) "
           "and the solver's update alone [ms]; docs/realtime.md.", "",
           "| flight | flight [s] | process [s] | x real time | step median / p95 / max | update median / p95 / max |",
           "|---|---|---|---|---|---|"]
    for c in res["cells"]:
        if c["estimator"] != "graph" or c["bias"] != "none" or not c.get("step_ms"):
            continue
        st, up = c["step_ms"], c["update_ms"] or {}
        md.append("| %s | %s | %s | %s | %s / %s / %s | %s / %s / %s |" % (
            c["flight"], fmt(c.get("online_duration_s"), 1), fmt(c.get("wall_s"), 1), fmt(c.get("realtime_factor"), 1),
            fmt(st.get("median"), 2), fmt(st.get("p95"), 2), fmt(st.get("max"), 1),
            fmt(up.get("median"), 2), fmt(up.get("p95"), 2), fmt(up.get("max"), 1)))
    md += ["", "![ATE](figures/real_ate.png)"]
    return md


def real_figure(a, res):
    """figures/real_ate.png: smoothed / online / odometry ATE of every cell with a result, diverged or failed (those
    have no bar and are labelled DIVERGED / FAILED)."""
    cells = [c for c in res["cells"] if c["status"] in ("ok", "diverged", "failed")]
    cells_figure(os.path.join(a.out, "figures", "real_ate.png"), cells,
                 ["%s\n%s %s%s" % (c["flight"].replace("pilot", "p")[:14], c["estimator"][:8], c["bias"],
                                    "\n" + c["status"].upper() if c["status"] != "ok" else "") for c in cells],
                 "UTIL real UWB flights (%s)" % ("whole flights" if not res["duration_s"] else
                                                 "first %g s" % res["duration_s"]))


def run(a, eng, command):
    """The UTIL flights x estimators x bias handling: OUT/report.md, OUT/results.json, OUT/figures/real_ate.png.
    Exit 1 without the data, 3 when some cell failed (the outputs are still written)."""
    a.util_dir = a.util_dir or util_uwb_dir()
    if not a.util_dir:
        raise ExperimentError("no UTIL UWB data (docs/util_uwb.md): set TIL_UTIL_UWB_DIR or --util-dir, or put it at "
                         "../shared/data/util_uwb beside the source tree")
    if not os.path.exists(os.path.join(a.util_dir, REAL_CALIBRATION_LOG, "imu.csv")):
        raise ExperimentError("the UTIL folder %s lacks %s" % (a.util_dir, REAL_CALIBRATION_LOG))
    flights = real_flights(a.util_dir)
    if not flights:
        raise ExperimentError("the UTIL folder %s has no flight folder (imu.csv, anchors.csv, twr.csv or tdoa.csv)" % a.util_dir)
    ests = a.estimators.split(",")
    unknown = [e for e in ests if e not in REAL_ESTIMATORS]
    if unknown:
        raise ExperimentError("unknown estimator(s) %s (of %s)" % (",".join(unknown), ",".join(REAL_ESTIMATORS)))
    os.makedirs(os.path.join(a.out, "calibration"), exist_ok=True)
    bias_file = os.path.join(a.out, "calibration", "bias.yaml")
    cal_report = os.path.join(a.out, "calibration", "calibration.json")
    p = subprocess.run([tool("calibrate_uwb"), "--data", os.path.join(a.util_dir, REAL_CALIBRATION_LOG),
                        "--out", bias_file, "--report", cal_report], stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, universal_newlines=True)
    if p.returncode != 0:
        raise ExperimentError("calibrate_uwb failed (exit %d): %s" % (p.returncode, p.stderr.strip()[-1000:]))
    tool("offline_run")
    res = {"suite": "real", "command": command,
           "util_dir": a.util_dir, "duration_s": a.duration, "estimators": ests,
           "calibration": {"log": REAL_CALIBRATION_LOG, "bias_file": os.path.relpath(bias_file, a.out),
                           "range_bias": load_json(cal_report).get("range_bias")},
           "cells": []}
    todo = [real_cell(a, f, m, c, e, b, bias_file) for f, m, c, biases in flights for b in biases for e in ests]
    runs = run_offline_cells([c for _, c in todo if c is not None], eng)
    for rec, cell in todo:
        if cell is not None:
            suite_cell_result(rec, runs.pop(0), cell.out, a.out, cell.meta, rec["measurements"])
        res["cells"].append(rec)
    for i, rec in enumerate(res["cells"]):
        print("%-18s %-16s bias %-10s %-14s ATE %s / %s / %s m" % (
            rec["flight"], rec["estimator"], rec["bias"], rec["status"], fmt(rec["ate_smoothed_m"], 4),
            fmt(rec["ate_online_m"], 4), fmt(rec["ate_odometry_m"], 4)), flush=True)
    res["summary"] = real_summary(res["cells"])
    with open(os.path.join(a.out, "results.json"), "w") as fh:
        json.dump(res, fh, indent=1)
    rc = 3 if any(c["status"] == "failed" for c in res["cells"]) else 0
    try:
        real_figure(a, res)
    except ExperimentError as e:
        print("experiment real: error: %s: no figure" % e, file=sys.stderr)
        rc = rc or 1
    md = real_report(a, res)
    with open(os.path.join(a.out, "report.md"), "w") as fh:
        fh.write("\n".join(md) + "\n")
    print("\n".join(md))
    print("written: %s/report.md, results.json, figures/real_ate.png" % a.out)
    return rc


