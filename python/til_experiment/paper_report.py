"""Turn a paper-suite results folder (results.json, written by the suite from its cells) into report.md, summary.csv,
summary.json and table2.csv: Table II (TOA range error per BS) and Table III (pose errors, mean +- std over seeds)
beside the paper's values (include/toa_imu_localization/eval/paper_reference.h, carried in results.json), the
targets of issue 5, solver timings and the machine.

Command line: scripts/experiment --suite report RESULTS_DIR [--command "..."] (the paper suite calls write_report).
Standard library only.
"""
import csv
import json
import math
import os
from .common import ExperimentError

SCENARIO_ORDER = ["quadriga_industrial_los", "3gpp_38901_indoor_los", "mmmagic_indoor_los"]
LABEL = {"quadriga_industrial_los": "QuaDRiGa-Industrial-LOS", "3gpp_38901_indoor_los": "3GPP-38.901-Indoor-LOS",
         "mmmagic_indoor_los": "mmMAGIC-Indoor-LOS"}
# Table II of the paper (PAPER_FACTS.md); the records carry it too, this is the fallback for missing BSs.
METRICS = [  # key in the summary, how to get it from a record, label
    ("ate", lambda r: r["smoothed"]["ate_m"], "ATE"),
    ("ex", lambda r: r["smoothed"]["rmse_xyz_m"][0], "E_x"),
    ("ey", lambda r: r["smoothed"]["rmse_xyz_m"][1], "E_y"),
    ("ez", lambda r: r["smoothed"]["rmse_xyz_m"][2], "E_z"),
    ("rpe_t", lambda r: r["smoothed"]["rpe_consecutive"]["trans_m"], "RPE_t"),
    ("rpe_r", lambda r: r["smoothed"]["rpe_consecutive"]["rot_deg"], "RPE_R"),
    ("rpe1s_t", lambda r: r["smoothed"]["rpe_1s"]["trans_m"], "RPE_t 1 s"),
    ("rpe1s_r", lambda r: r["smoothed"]["rpe_1s"]["rot_deg"], "RPE_R 1 s"),
    ("ate_aligned", lambda r: r["smoothed"]["ate_aligned_m"], "ATE SE(3)-aligned"),
    ("median", lambda r: r["smoothed"]["median_m"], "median error"),
    ("max", lambda r: r["smoothed"]["max_m"], "max error"),
    ("rot_tilt", lambda r: r["smoothed"]["rot_rmse_roll_pitch_deg"], "roll/pitch RMSE"),
    ("rot_yaw", lambda r: r["smoothed"]["rot_rmse_yaw_deg"], "yaw RMSE"),
    ("h50", lambda r: r["smoothed"]["horizontal_error_m"]["p50"], "horizontal 50 %"),
    ("h80", lambda r: r["smoothed"]["horizontal_error_m"]["p80"], "horizontal 80 %"),
    ("h90", lambda r: r["smoothed"]["horizontal_error_m"]["p90"], "horizontal 90 %"),
    ("v50", lambda r: r["smoothed"]["vertical_error_m"]["p50"], "vertical 50 %"),
    ("v80", lambda r: r["smoothed"]["vertical_error_m"]["p80"], "vertical 80 %"),
    ("v90", lambda r: r["smoothed"]["vertical_error_m"]["p90"], "vertical 90 %"),
    ("ate_online", lambda r: r["online"]["ate_m"], "ATE online"),
    ("ez_online", lambda r: r["online"]["rmse_xyz_m"][2], "E_z online"),
    ("rpe_t_online", lambda r: r["online"]["rpe_consecutive"]["trans_m"], "RPE_t online"),
    ("upd_sum", lambda r: r["timing"]["sum_s"], "update sum"),
    ("upd_mean", lambda r: r["timing"]["mean_ms"], "update mean"),
    ("upd_median", lambda r: r["timing"]["median_ms"], "update median"),
    ("upd_p95", lambda r: r["timing"]["p95_ms"], "update p95"),
    ("upd_max", lambda r: r["timing"]["max_ms"], "update max"),
]


def fail(msg):
    raise ExperimentError(msg)


def load(results_dir):
    if not os.path.isdir(results_dir):
        fail(f"results folder {results_dir} does not exist")
    path = os.path.join(results_dir, "results.json")
    if not os.path.isfile(path):
        fail(f"{path} does not exist (run scripts/experiment first)")
    try:
        with open(path) as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        fail(f"cannot read {path}: {e}")
    if not isinstance(data.get("records"), list) or not data["records"]:
        fail(f"{path} has no records")
    return data


def mean_std(xs):
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    if not xs:
        return float("nan"), float("nan"), 0
    m = sum(xs) / len(xs)
    s = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0
    return m, s, len(xs)


def summarise(records):
    groups = {}
    for r in records:
        if not r.get("ok"):
            continue
        groups.setdefault((r["scenario"], r["mode"], r["num_bs"]), []).append(r)
    rows = []
    for key in sorted(groups, key=lambda k: (SCENARIO_ORDER.index(k[0]) if k[0] in SCENARIO_ORDER else 9, k[1] != "paper",
                                             k[1], k[2])):
        rs = groups[key]
        row = {"scenario": key[0], "mode": key[1], "num_bs": key[2], "seeds": len(rs)}
        for name, get, _ in METRICS:
            vals = []
            for r in rs:
                try:
                    vals.append(get(r))
                except (KeyError, TypeError, IndexError):
                    vals.append(None)
            row[name + "_mean"], row[name + "_std"], _n = mean_std(vals)
        p = rs[0].get("paper")
        row["paper"] = p
        row["ratio_ate"] = row["ate_mean"] / p["ate_m"] if p else float("nan")
        target = rs[0].get("target_ate_m")
        row["target_ate_m"] = target
        row["target_met"] = (row["ate_mean"] <= target) if target is not None else None
        row["seeds_meeting_target"] = sum(1 for r in rs if r.get("target_met")) if target is not None else None
        row["updates_failed"] = sum(r.get("updates_failed", 0) for r in rs)
        row["updates_damped"] = sum(r.get("updates_damped", 0) for r in rs)
        rows.append(row)
    return rows


def table2(records):
    """Per scenario and mode: per-BS error pooled over seeds from the runs with the most BSs."""
    out = {}
    for r in records:
        if not r.get("ok"):
            continue
        key = (r["scenario"], r["mode"])
        if key in out and out[key]["num_bs"] > r["num_bs"]:
            continue
        if key not in out or out[key]["num_bs"] < r["num_bs"]:
            out[key] = {"num_bs": r["num_bs"], "runs": [], "bs": {}}
        out[key]["runs"].append(r)
    result = []
    for (scen, mode), g in sorted(out.items(), key=lambda kv: (SCENARIO_ORDER.index(kv[0][0])
                                                                if kv[0][0] in SCENARIO_ORDER else 9, kv[0][1])):
        per_bs = {}
        for r in g["runs"]:
            for t in r["toa"]:
                acc = per_bs.setdefault(t["bs_id"], {"n": 0, "s": 0.0, "s2": 0.0, "missed": 0, "max_abs": 0.0,
                                                     "paper_mean": t.get("paper_mean_m"),
                                                     "paper_std": t.get("paper_std_m")})
                n = t["count"]
                acc["missed"] += t["missed"]
                if n and t["mean_m"] is not None:
                    m, s = t["mean_m"], t["std_m"] or 0.0
                    acc["n"] += n
                    acc["s"] += n * m
                    acc["s2"] += (n - 1) * s * s + n * m * m
                    acc["max_abs"] = max(acc["max_abs"], t["max_abs_m"] or 0.0)
        bss = []
        for bs_id in sorted(per_bs):
            a = per_bs[bs_id]
            n = a["n"]
            m = a["s"] / n if n else float("nan")
            s = math.sqrt(max(0.0, (a["s2"] - n * m * m) / (n - 1))) if n > 1 else float("nan")
            bss.append({"bs_id": bs_id, "count": n, "missed": a["missed"], "mean_m": m, "std_m": s,
                        "max_abs_m": a["max_abs"], "paper_mean_m": a["paper_mean"], "paper_std_m": a["paper_std"]})
        result.append({"scenario": scen, "mode": mode, "num_bs": g["num_bs"], "seeds": len(g["runs"]), "bs": bss})
    return result


def clean(o):
    """NaN/inf -> None, so that the JSON is valid."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [clean(v) for v in o]
    return o


def f(x, nd=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{nd}f}"


def pm(row, name, nd=3):
    return f"{f(row[name + '_mean'], nd)} ± {f(row[name + '_std'], nd)}"


def ate_summary_table(rows):
    """Smoothed ATE per scenario and BS count, both TOA modes, beside the paper's Table III (mean ± std over seeds,
    ✓ / ✗ the target), as Markdown table lines."""
    L = ["| Scenario | BSs | paper [m] | ours, paper TOA mode [m] | ratio | ours, refined TOA mode [m] | ratio |",
         "|---|---|---|---|---|---|---|"]
    by = {(r["scenario"], r["num_bs"], r["mode"]): r for r in rows}
    for scen, k in sorted({(r["scenario"], r["num_bs"]) for r in rows},
                          key=lambda x: (SCENARIO_ORDER.index(x[0]) if x[0] in SCENARIO_ORDER else 9, x[1])):
        rp, rr = by.get((scen, k, "paper")), by.get((scen, k, "refined"))
        paper_ate = (rp or rr)["paper"]["ate_m"] if (rp or rr)["paper"] else None
        cells = []
        for r in (rp, rr):
            if r is None:
                cells += ["-", "-"]
                continue
            mark = "" if r["target_met"] is None else (" ✓" if r["target_met"] else " ✗")
            cells += [pm(r, "ate") + mark, f(r["ratio_ate"], 2)]
        L.append(f"| {LABEL.get(scen, scen)} | {k} | {f(paper_ate, 4)} | " + " | ".join(cells) + " |")
    return L


def cdf_table(rows):
    """Horizontal and vertical error of the smoothed trajectory at 50 / 80 / 90 % of its CDF (3GPP TR 38.857's
    positioning metric), mean over seeds of each run's points (eval/metrics.h computes them per run)."""
    L = ["## Horizontal and vertical error at 50 / 80 / 90 % of the CDF (TR 38.857) [m]\n",
         "Smoothed trajectory, every node; each run's CDF points (`horizontal_error_m`, `vertical_error_m` of its "
         "record), mean over seeds. Figure: `figures/error_cdf.png`.\n",
         "| Scenario | BSs | mode | horizontal 50 % | 80 % | 90 % | vertical 50 % | 80 % | 90 % |",
         "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (SCENARIO_ORDER.index(r["scenario"]) if r["scenario"] in SCENARIO_ORDER
                                         else 9, r["num_bs"], r["mode"] != "paper")):
        L.append(f"| {LABEL.get(r['scenario'], r['scenario'])} | {r['num_bs']} | {r['mode']} | " +
                 " | ".join(f(r[k + "_mean"]) for k in ("h50", "h80", "h90", "v50", "v80", "v90")) + " |")
    L.append("")
    return L


def markdown(data, rows, t2, command):
    L = []
    q = " (quick: reduced set)" if data.get("quick") else ""
    L.append(f"# Experiment report{q}\n")
    L.append(f"Generated {data.get('generated', '?')} by `{command}`." if command else
             f"Generated {data.get('generated', '?')}.")
    L.append(f"Data: `{data['data']}` ({f(data.get('duration_s'), 1)} s of flight); seeds {data['first_seed']}.."
             f"{data['first_seed'] + data['seeds'] - 1}; {data['num_runs']} runs on {data['threads']} workers "
             f"in **{f(data['sweep_wall_s'], 1)} s** wall time" +
             (f" ({f(data['sweep_cpu_s'], 1)} CPU s, i.e. {f(data['sweep_cpu_s'] / data['threads'], 1)} s on "
              f"{data['threads']} otherwise idle cores)." if data.get("sweep_cpu_s") else "."))
    ev = data.get("evaluation", {})
    L.append(f"Evaluation: smoothed (final MAP) trajectory, every 10 Hz node against the {ev.get('association', 'nearest')} "
             f"ground-truth pose within {ev.get('max_dt_s', 0.02)} s, no alignment (as the paper); RPE between "
             "consecutive nodes (the paper's apparent choice) and over 1 s.\n")

    L.append("## Summary: smoothed ATE against the paper's Table III (mean ± std over seeds)\n")
    L += ate_summary_table(rows)
    L.append("\n✓ / ✗: target of issue 5 met / missed (paper mode: <= the paper's ATE; refined mode with 5 BSs: "
             "mmMAGIC <= 0.05 m, 3GPP <= 0.10 m, Industrial <= 0.25 m).\n")

    m = data.get("machine", {})
    L.append("## Machine\n")
    L.append(f"{m.get('cpu', '?')}, {m.get('logical_cpus', '?')} logical CPUs, {m.get('memory', '?')}; {m.get('os', '?')}, "
             f"{m.get('kernel', '?')}; GCC {m.get('compiler', '?')}, {m.get('build', '?')}. Load average at start "
             f"`{data.get('loadavg_start', '?')}`, at end `{data.get('loadavg_end', '?')}` (the machine is shared).\n")

    L.append("## Table II: TOA range error per BS (measured - true) [m]\n")
    L.append("Ours: pooled over all epochs and seeds of the runs with the most BSs; detected ranges only (misses "
             "counted). Paper: Table II.\n")
    for g in t2:
        L.append(f"**{LABEL.get(g['scenario'], g['scenario'])}, {g['mode']} mode** ({g['seeds']} seeds, {g['num_bs']} BSs)\n")
        L.append("| | " + " | ".join(f"TOA#{b['bs_id']}" for b in g["bs"]) + " |")
        L.append("|---|" + "---|" * len(g["bs"]))
        L.append("| mean ours | " + " | ".join(f(b["mean_m"], 4) for b in g["bs"]) + " |")
        L.append("| mean paper | " + " | ".join(f(b["paper_mean_m"], 4) for b in g["bs"]) + " |")
        L.append("| std ours | " + " | ".join(f(b["std_m"], 4) for b in g["bs"]) + " |")
        L.append("| std paper | " + " | ".join(f(b["paper_std_m"], 4) for b in g["bs"]) + " |")
        L.append("| std ratio | " + " | ".join(
            f(b["std_m"] / b["paper_std_m"], 2) if b["paper_std_m"] else "-" for b in g["bs"]) + " |")
        L.append("| max abs ours | " + " | ".join(f(b["max_abs_m"], 2) for b in g["bs"]) + " |")
        L.append("| missed | " + " | ".join(str(b["missed"]) for b in g["bs"]) + " |")
        L.append("")

    for mode in ("paper", "refined"):
        mrows = [r for r in rows if r["mode"] == mode]
        if not mrows:
            continue
        L.append(f"## Table III: pose errors, {mode} TOA mode (mean ± std over seeds)\n")
        L.append("| Scenario | BSs | ATE [m] | paper | ratio | E_x | E_y | E_z | paper E_x / E_y / E_z | RPE_t [m] | paper "
                 "| RPE_R [deg] | paper | target | met |")
        L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for r in mrows:
            p = r["paper"] or {}
            pxyz = p.get("rmse_xyz_m", [None] * 3)
            met = "-" if r["target_met"] is None else ("yes" if r["target_met"] else
                                                      f"**no** (+{f(r['ate_mean'] - r['target_ate_m'], 3)} m)")
            L.append(f"| {LABEL.get(r['scenario'], r['scenario'])} | {r['num_bs']} | {pm(r, 'ate')} | {f(p.get('ate_m'), 4)} "
                     f"| {f(r['ratio_ate'], 2)} | {pm(r, 'ex')} | {pm(r, 'ey')} | {pm(r, 'ez')} | "
                     f"{f(pxyz[0], 3)} / {f(pxyz[1], 3)} / {f(pxyz[2], 3)} | {pm(r, 'rpe_t', 4)} | {f(p.get('rpe_t_m'), 4)} "
                     f"| {pm(r, 'rpe_r')} | {f(p.get('rpe_r_deg'), 4)} | {f(r['target_ate_m'], 3)} | {met} |")
        L.append("")
        L.append(f"Secondary metrics, {mode} mode (mean over seeds): SE(3)-aligned ATE, median / max error, RPE over 1 s, "
                 "rotation split, online (newest estimate at each update) trajectory.\n")
        L.append("| Scenario | BSs | ATE aligned | median | max | RPE_t 1 s [m] | RPE_R 1 s [deg] | roll/pitch RMSE [deg] "
                 "| yaw RMSE [deg] | ATE online | E_z online |")
        L.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for r in mrows:
            L.append(f"| {LABEL.get(r['scenario'], r['scenario'])} | {r['num_bs']} | {f(r['ate_aligned_mean'])} | "
                     f"{f(r['median_mean'])} | {f(r['max_mean'])} | {f(r['rpe1s_t_mean'], 4)} | {f(r['rpe1s_r_mean'])} | "
                     f"{f(r['rot_tilt_mean'])} | {f(r['rot_yaw_mean'])} | {f(r['ate_online_mean'])} | "
                     f"{f(r['ez_online_mean'])} |")
        L.append("")

    L += cdf_table(rows)

    L.append("## Targets (issue 5)\n")
    paper_rows = [r for r in rows if r["mode"] == "paper" and r["target_ate_m"] is not None]
    ok = [r for r in paper_rows if r["target_met"]]
    L.append(f"- Paper TOA mode, ATE <= the paper's: met in {len(ok)} of {len(paper_rows)} configurations (mean over seeds).")
    for r in paper_rows:
        if not r["target_met"]:
            L.append(f"  - missed: {LABEL.get(r['scenario'], r['scenario'])}, {r['num_bs']} BSs: {f(r['ate_mean'])} m vs "
                     f"{f(r['target_ate_m'], 4)} m (+{f(r['ate_mean'] - r['target_ate_m'])} m, x{f(r['ratio_ate'], 2)}); "
                     f"{r['seeds_meeting_target']} of {r['seeds']} seeds meet it.")
    for r in rows:
        if r["mode"] == "refined" and r["target_ate_m"] is not None:
            verdict = "met" if r["target_met"] else f"**missed by {f(r['ate_mean'] - r['target_ate_m'])} m**"
            L.append(f"- Refined mode, {LABEL.get(r['scenario'], r['scenario'])}, {r['num_bs']} BSs: ATE {pm(r, 'ate', 4)} m, "
                     f"target <= {f(r['target_ate_m'], 2)} m: {verdict} ({r['seeds_meeting_target']} of {r['seeds']} seeds).")
    L.append("")

    L.append("## Solver timing per update (graph construction + incremental update + newest estimate read)\n")
    tr = data.get("timing_run")
    pt = data.get("paper_timing", {})
    L.append("| run | updates | sum [s] | mean [ms] | median [ms] | p95 [ms] | max [ms] |")
    L.append("|---|---|---|---|---|---|---|")
    if tr:
        t = tr["timing"]
        L.append(f"| ours, {LABEL.get(tr['scenario'], tr['scenario'])} {tr['mode']} {tr['num_bs']} BSs seed {tr['seed']}, alone on "
                 f"one worker | {t['updates']} | {f(t['sum_s'])} | {f(t['mean_ms'])} | {f(t['median_ms'])} | "
                 f"{f(t['p95_ms'])} | {f(t['max_ms'])} |")
    five = [r for r in rows if r["num_bs"] == max(x["num_bs"] for x in rows)]
    for r in five:
        L.append(f"| sweep ({data['threads']} workers), {LABEL.get(r['scenario'], r['scenario'])} {r['mode']} {r['num_bs']} BSs, "
                 f"mean of {r['seeds']} seeds | | {f(r['upd_sum_mean'])} | {f(r['upd_mean_mean'])} | "
                 f"{f(r['upd_median_mean'])} | {f(r['upd_p95_mean'])} | {f(r['upd_max_mean'])} |")
    L.append(f"| paper (i9-10885H, partly Python) | | {f(pt.get('sum_s'))} | {f(pt.get('mean_ms'), 1)} | "
             f"{f(pt.get('median_ms'), 1)} | - | - |")
    L.append("")
    L.append(f"The sweep runs {data['threads']} workers on a {m.get('logical_cpus', '?')}-CPU machine shared with other "
             "work, so its per-update times include contention; the single-thread run is the fairer figure. The final "
             "Gauss-Newton refinement of the whole graph (once per run, not per update) is not included: "
             + (f"{f(tr['refine_ms'], 1)} ms in the timing run." if tr else "see results.json."))
    failed = [r for r in data["records"] if not r.get("ok")]
    if failed:
        L.append("\n## Failed runs\n")
        for r in failed:
            L.append(f"- {r['scenario']} {r['mode']} {r['num_bs']} BSs seed {r['seed']}: {r.get('error')}")
    upd_failed = sum(r["updates_failed"] for r in rows)
    L.append(f"\nSolver updates that failed: {upd_failed}; damped (non-positive-definite block retried with "
             f"damping): {sum(r['updates_damped'] for r in rows)} over all runs.")
    L.append("\n## Figures\n")
    for name, cap in [("fig3_boxplot.png", "Translation error per scenario and BS count (paper Fig. 3)"),
                      ("fig4_trajectory.png", "3D trajectory coloured by error, with attitude arrows (paper Fig. 4)"),
                      ("fig2_correlation.png", "PRS correlation profile, threshold, detected and true peaks (paper Fig. 2)"),
                      ("error_over_time.png", "Position error over time per axis")]:
        if os.path.exists(os.path.join(data.get("_dir", "."), "figures", name)):
            L.append(f"![{cap}](figures/{name})\n\n{cap}.\n")
    return "\n".join(L) + "\n"


def write_report(results_dir, command=""):
    """RESULTS_DIR/report.md, summary.csv, summary.json and table2.csv from RESULTS_DIR/results.json."""
    data = load(results_dir)
    data["_dir"] = results_dir
    rows = summarise(data["records"])
    t2 = table2(data["records"])
    try:
        with open(os.path.join(results_dir, "summary.json"), "w") as fh:
            json.dump(clean({"table3": rows, "table2": t2}), fh, indent=1, allow_nan=False)
        with open(os.path.join(results_dir, "summary.csv"), "w", newline="") as fh:
            keys = ["scenario", "mode", "num_bs", "seeds"] + [k for n, _, _ in METRICS for k in (n + "_mean", n + "_std")] + \
                   ["paper_ate_m", "ratio_ate", "target_ate_m", "target_met"]
            w = csv.writer(fh)
            w.writerow(keys)
            for r in rows:
                rr = dict(r)
                rr["paper_ate_m"] = r["paper"]["ate_m"] if r["paper"] else ""
                w.writerow([("" if isinstance(rr[k], float) and not math.isfinite(rr[k]) else rr[k]) for k in keys])
        with open(os.path.join(results_dir, "table2.csv"), "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["scenario", "mode", "num_bs", "seeds", "bs_id", "count", "missed", "mean_m", "std_m", "max_abs_m",
                        "paper_mean_m", "paper_std_m"])
            for g in t2:
                for b in g["bs"]:
                    w.writerow([g["scenario"], g["mode"], g["num_bs"], g["seeds"], b["bs_id"], b["count"], b["missed"],
                                b["mean_m"], b["std_m"], b["max_abs_m"], b["paper_mean_m"], b["paper_std_m"]])
        with open(os.path.join(results_dir, "report.md"), "w") as fh:
            fh.write(markdown(data, rows, t2, command))
    except OSError as e:
        fail(f"cannot write into {results_dir}: {e}")
    print(f"experiment: wrote report.md, summary.csv, summary.json, table2.csv in {results_dir}")



BEGIN = "<!-- generated by `scripts/experiment --suite publish DIR` from a paper results folder: begin -->"
END = "<!-- generated: end -->"
FIGURES = [("fig3_boxplot.png", "Translation error per scenario and BS count (paper Fig. 3)"),
           ("fig4_trajectory.png", "3D trajectory coloured by error (paper Fig. 4)"),
           ("fig2_correlation.png", "PRS correlation profile with threshold, detected and true peak (paper Fig. 2)"),
           ("error_cdf.png", "CDF of the horizontal and vertical error (TR 38.857's metric)")]
EXTRA_FIGURES = [("error_over_time.png", "Signed position error per axis over time")]  # docs/experiment.md


def published_block(data, rows, t2):
    """The generated part of docs/results/paper_v1_01.md: what ran, Table III's summary, Table II's std, the CDF
    points of the 5-BS runs, the timing run, the figures."""
    L = [BEGIN, ""]
    L.append(f"`{data.get('command') or 'scripts/experiment'}` ran {data['num_runs']} runs ({data.get('cells', '?')} "
             f"cells) in {f(data['sweep_wall_s'], 1)} s on " +
             (f"the Dask cluster {data['scheduler']} " if data.get("scheduler") else f"{data['threads']} local workers ") +
             f"({m_cpu(data)}; load average `{data.get('loadavg_start', '?')}` at the start), generated "
             f"{data.get('generated', '?')}. Smoothed trajectory, nearest ground-truth pose within 20 ms, unaligned, "
             "as the paper. Smoothed ATE in metres, mean ± std over seeds; ✓ / ✗: target met / missed (paper mode: "
             "at or below the paper's ATE; refined mode, 5 BSs: mmMAGIC ≤ 0.05 m, 3GPP ≤ 0.10 m, Industrial ≤ "
             "0.25 m).")
    L.append("")
    L += ate_summary_table(rows)
    L.append("")
    if t2:
        kmax = max(g["num_bs"] for g in t2)
        L.append(f"TOA range error (Table II; measured minus true; {kmax} BSs, seeds pooled; std in metres, "
                 "BS1..BS%d):" % kmax)
        L.append("")
        L.append("| Scenario | paper | ours, paper mode | ours, refined mode |")
        L.append("|---|---|---|---|")
        for scen in SCENARIO_ORDER:
            gs = {g["mode"]: g for g in t2 if g["scenario"] == scen and g["num_bs"] == kmax}
            if not gs:
                continue
            any_g = next(iter(gs.values()))
            paper = " ".join(f(b["paper_std_m"]) for b in any_g["bs"])
            ours = [" ".join(f(b["std_m"]) for b in gs[m]["bs"]) if m in gs else "-" for m in ("paper", "refined")]
            L.append(f"| {LABEL.get(scen, scen)} | {paper} | {ours[0]} | {ours[1]} |")
        L.append("")
        L.append(f"Horizontal and vertical error at 50 / 80 / 90 % of the CDF (TR 38.857's metric), {kmax} BSs, "
                 "smoothed, mean over seeds of each run's points, in metres (every configuration: `DIR/report.md`):")
        L.append("")
        L.append("| Scenario | mode | horizontal 50 / 80 / 90 % | vertical 50 / 80 / 90 % |")
        L.append("|---|---|---|---|")
        for r in sorted([r for r in rows if r["num_bs"] == kmax],
                        key=lambda r: (SCENARIO_ORDER.index(r["scenario"]) if r["scenario"] in SCENARIO_ORDER else 9,
                                       r["mode"] != "paper")):
            L.append(f"| {LABEL.get(r['scenario'], r['scenario'])} | {r['mode']} | " +
                     " / ".join(f(r[k + "_mean"]) for k in ("h50", "h80", "h90")) + " | " +
                     " / ".join(f(r[k + "_mean"]) for k in ("v50", "v80", "v90")) + " |")
        L.append("")
    tr = data.get("timing_run")
    if tr:
        t = tr["timing"]
        L.append(f"Solver time per update (graph construction, incremental update, newest estimate read) of one run "
                 f"alone on one worker ({LABEL.get(tr['scenario'], tr['scenario'])}, {tr['mode']} mode, "
                 f"{tr['num_bs']} BSs): total {f(t['sum_s'])} s, mean {f(t['mean_ms'])} ms, median "
                 f"{f(t['median_ms'])} ms, p95 {f(t['p95_ms'])} ms, max {f(t['max_ms'])} ms. The paper reports "
                 f"{data.get('paper_timing', {}).get('sum_s', '?')} s, {data.get('paper_timing', {}).get('mean_ms', '?')}"
                 f" ms and {data.get('paper_timing', {}).get('median_ms', '?')} ms (an i9 laptop, partly Python).")
        L.append("")
    for name, caption in FIGURES:
        L.append(f"![{caption}](../images/experiment_{name})")
    L += ["", END]
    return "\n".join(L)


def m_cpu(data):
    m = data.get("machine", {})
    return f"{m.get('cpu', '?')}, {m.get('logical_cpus', '?')} logical CPUs"


DETAIL_SECTIONS = ("## Table II:", "## Table III:", "## Solver timing")


def detail_block(results_dir):
    """The generated part of docs/experiment.md: the sections of RESULTS_DIR/report.md with every metric (Table II
    per BS, Table III per axis and RPE, both modes, the solver timings), one heading level down."""
    try:
        text = open(os.path.join(results_dir, "report.md")).read()
    except OSError as e:
        fail(f"cannot read {results_dir}/report.md: {e}")
    out, keep = [], False
    for line in text.splitlines():
        if line.startswith("## "):
            keep = line.startswith(DETAIL_SECTIONS)
            if keep:
                line = "#" + line
        if keep:
            out.append(line)
    return "\n".join([BEGIN, ""] + out + ["", END])


def replace_block(page, block):
    try:
        text = open(page).read()
    except OSError as e:
        fail(f"cannot read {page}: {e}")
    if BEGIN not in text or END not in text:
        fail(f"{page} has no generated block (the lines {BEGIN} and {END})")
    head, rest = text.split(BEGIN, 1)
    try:
        with open(page + ".tmp", "w") as fh:
            fh.write(head + block + rest.split(END, 1)[1])
        os.replace(page + ".tmp", page)
    except OSError as e:
        fail(f"cannot write {page}: {e}")


def publish(results_dir, page, images_dir, detail_page=None):
    """Replace the generated block of PAGE (between BEGIN and END) with RESULTS_DIR's tables, that of DETAIL_PAGE
    (if given) with its report's detailed tables, and copy its figures into IMAGES_DIR as experiment_NAME.png. The
    rest of the pages (the analysis) is left as it is."""
    import shutil
    data = load(results_dir)
    rows = summarise(data["records"])
    t2 = table2(data["records"])
    for name, _ in FIGURES + EXTRA_FIGURES:
        src = os.path.join(results_dir, "figures", name)
        if not os.path.isfile(src):
            fail(f"{src} does not exist (scripts/experiment --suite plots {results_dir})")
    replace_block(page, published_block(data, rows, t2))
    if detail_page:
        replace_block(detail_page, detail_block(results_dir))
    try:
        for name, _ in FIGURES + EXTRA_FIGURES:
            shutil.copyfile(os.path.join(results_dir, "figures", name),
                            os.path.join(images_dir, "experiment_" + name))
    except OSError as e:
        fail(f"cannot write into {images_dir}: {e}")
    print(f"experiment: wrote the generated block of {page}" + (f" and {detail_page}" if detail_page else "") +
          f", {len(FIGURES + EXTRA_FIGURES)} figures in {images_dir}")
