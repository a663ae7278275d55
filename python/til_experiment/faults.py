"""Suite "faults" (scripts/fault_suite): the estimator under the faults of sim/faults.h, offline and
through the ROS nodes, on EuRoC V1_01 (mmMAGIC, 5 BSs, paper TOA mode, seed 1). Writes OUT/fault_suite.json and
OUT/fault_suite.md and prints the table. Every ATE and per-pose error comes from the C++ evaluate tool against the
complete (unfaulted) ground truth of the dataset: unaligned, nearest ground-truth pose within 20 ms.

Recovery time (outage and gap rows): e_f(t) is the online trajectory's position error at its stamp t, e_c(t) the
clean run's (same path: offline against offline clean, ROS against ROS clean) at the same stamp (to 1 ms). With
t_end the end of the fault (the end of the last gap for random gaps), the recovery time is the smallest t - t_end
(t >= t_end, an online stamp) such that e_f(s) <= 1.2 e_c(s) at every common stamp s in [t, t + 1 s]. null: never.
"""
import json
import os
import shutil
import signal
import subprocess
import time

from .common import BUILD, ROOT, ExperimentError, UsageError, fmt, load_json, ros_graph_settings, tool
from .engine import Cell, run_cells

RADIO = ["--scenario", "mmmagic_indoor_los", "--mode", "paper", "--num-bs", "5", "--seed", "1"]
RECOVERY_FACTOR = 1.2
RECOVERY_HOLD_S = 1.0

# (name, path, fault spec, options); path offline | ros. Fault times count from the first ground-truth pose.
FULL = [
    ("clean", "offline", "", {}),
    ("outliers 20% +2..20 m", "offline", "outliers=0.2:2:20", {}),
    ("outage BS 1+2, 30-70 s", "offline", "outage=1+2@30:40", {"fault_end_s": 70.0}),
    ("IMU gap 0.1 s @50 s", "offline", "imu_gap=50:0.1", {"fault_end_s": 50.1}),
    ("IMU gap 1 s @50 s", "offline", "imu_gap=50:1", {"fault_end_s": 51.0}),
    ("IMU gap 2 s @50 s", "offline", "imu_gap=50:2", {"fault_end_s": 52.0}),
    ("30 random IMU gaps 0.1-1.65 s", "offline", "random_imu_gaps=30:0.1:1.65", {"fault_end_s": "last_gap"}),
    ("30 random IMU gaps, multilateration", "offline", "random_imu_gaps=30:0.1:1.65",
     {"estimator": "multilateration", "fault_end_s": "last_gap"}),
    ("ground-truth gap 5 s @60 s", "offline", "gt_gap=60:5", {"fault_end_s": 65.0}),
    ("IMU out of order 1%", "offline", "shuffle_imu=0.01", {}),
    ("ROS clean 10x", "ros", "", {"rate": 10}),
    ("ROS playback 40x", "ros", "", {"rate": 40}),
    ("ROS playback 100x", "ros", "", {"rate": 100}),
    # Faster than rosbag play reads the bag on this kind of machine: the playback as fast as it goes.
    ("ROS playback 1000x", "ros", "", {"rate": 1000}),
    ("ROS bag played twice 10x", "ros", "", {"rate": 10, "twice": True}),
    ("ROS outliers 20% +2..20 m", "ros", "outliers=0.2:2:20", {"rate": 10}),
    ("ROS outage BS 1+2, 30-70 s", "ros", "outage=1+2@30:40", {"rate": 10, "fault_end_s": 70.0}),
    ("ROS IMU gap 0.1 s @50 s", "ros", "imu_gap=50:0.1", {"rate": 10, "fault_end_s": 50.1}),
    ("ROS IMU gap 1 s @50 s", "ros", "imu_gap=50:1", {"rate": 10, "fault_end_s": 51.0}),
    ("ROS IMU gap 2 s @50 s", "ros", "imu_gap=50:2", {"rate": 10, "fault_end_s": 52.0}),
    ("ROS 30 random IMU gaps", "ros", "random_imu_gaps=30:0.1:1.65", {"rate": 10, "fault_end_s": "last_gap"}),
    ("ROS ground-truth gap 5 s @60 s", "ros", "gt_gap=60:5", {"rate": 10, "fault_end_s": 65.0}),
    ("ROS IMU out of order 1%", "ros", "shuffle_imu=0.01", {"rate": 10}),
]
# 30 s of flight: one row of each kind of path and fault source (data, ranges, time jump).
QUICK = [
    ("clean", "offline", "", {}),
    ("outliers 20% +2..20 m", "offline", "outliers=0.2:2:20", {}),
    ("IMU gap 1 s @15 s", "offline", "imu_gap=15:1", {"fault_end_s": 16.0}),
    ("ground-truth gap 5 s @15 s", "offline", "gt_gap=15:5", {"fault_end_s": 20.0}),
    ("ROS clean 10x", "ros", "", {"rate": 10}),
    ("ROS outliers 20% +2..20 m", "ros", "outliers=0.2:2:20", {"rate": 10}),
    ("ROS IMU gap 1 s @15 s", "ros", "imu_gap=15:1", {"rate": 10, "fault_end_s": 16.0}),
    ("ROS bag played twice 10x", "ros", "", {"rate": 10, "twice": True}),
]


def slug(name):
    return "".join(c if c.isalnum() else "_" for c in name).strip("_").lower()


def run_logged(cmd, log, timeout=900, env=None):
    with open(log, "w") as f:
        p = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, timeout=timeout, env=env)
    return p.returncode


def evaluate(data, est, csv=None):
    """The C++ evaluate tool (unaligned, nearest within 20 ms): its JSON record, None without a usable file."""
    if not os.path.isfile(est) or os.path.getsize(est) == 0:
        return None
    cmd = [tool("evaluate"), "--gt", data, "--est", est]
    if csv:
        cmd += ["--csv", csv]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        return None
    return json.loads(p.stdout)


def per_pose(csv):
    out = {}
    if not csv or not os.path.isfile(csv):
        return out
    with open(csv) as f:
        for line in f:
            v = line.strip().split(",")
            if not v or not v[0] or v[0][0].isalpha():
                continue
            out[round(float(v[0]), 3)] = float(v[4])
    return out


def recovery(fault, clean, t_end_abs):
    """Seconds after t_end_abs until the faulted online error is within 1.2x the clean one (see the file comment)."""
    common = sorted(t for t in fault if t in clean)
    for i, t in enumerate(common):
        if t < t_end_abs:
            continue
        ok = True
        for s in common[i:]:
            if s > t + RECOVERY_HOLD_S:
                break
            if fault[s] > RECOVERY_FACTOR * clean[s]:
                ok = False
                break
        if ok:
            return t - t_end_abs
    return None


def free_port():
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def offline_row_cell(name, row_dir, data, spec, opts, duration):
    """The cell of an offline row: offline_run with the row's fault (exit 1 is a result: the run failed visibly)."""
    cmd = [tool("offline_run"), "--data", os.path.abspath(data), "--out", row_dir, "--quiet"] + RADIO
    if duration:
        cmd += ["--duration", str(duration)]
    if spec:
        cmd += ["--fault", spec]
    if opts.get("estimator"):
        cmd += ["--estimator", opts["estimator"]]
    else:  # the graph as the ROS nodes run it, so that every ROS row has its offline twin
        for k, v in ros_graph_settings().items():
            cmd += ["--set", "%s=%s" % (k, v)]
    return Cell(name, row_dir, [cmd], ok_exits=(0, 1), deps=[tool("offline_run"), os.path.join(ROOT, "config")])


def offline_row(row_dir, rc):
    m = {}
    mp = os.path.join(row_dir, "metrics.json")
    if os.path.isfile(mp):
        m = json.load(open(mp))
    return {"exit_code": rc, "dropped": 0, "errors": int(m.get("updates_failed", 0)) if m else None,
            "rejected_inputs": sum(m.get("rejected_inputs", {}).values()) if m else None,
            "faults": m.get("faults"), "ranges_skipped_gt_gap": m.get("ranges_skipped_gt_gap"),
            "ate_odometry_m": m.get("ate_odometry_m")}


def run_ros(row_dir, data, spec, opts, duration, bags):
    # The bag holds the data faults (IMU gaps, ground-truth gaps, disorder); the generator node the range faults.
    bag_key = spec if any(k in spec for k in ("imu_gap", "gt_gap", "shuffle_imu")) else ""
    if bag_key not in bags:
        bag = os.path.join(os.path.dirname(row_dir), "bags", (slug(bag_key) or "clean") + ".bag")
        os.makedirs(os.path.dirname(bag), exist_ok=True)
        cmd = [tool("euroc_to_bag"), data, bag]
        if duration:
            cmd += ["--duration", str(duration)]
        if bag_key:
            cmd += ["--fault", bag_key]
        if run_logged(cmd, bag + ".log") != 0:
            raise ExperimentError("euroc_to_bag failed, see %s.log" % bag)
        bags[bag_key] = bag
    bag = bags[bag_key]
    env = dict(os.environ)
    port = free_port()
    env["ROS_MASTER_URI"] = "http://127.0.0.1:%d" % port
    env.setdefault("ROS_LOG_DIR", os.path.join(BUILD, "ros_log"))
    out = os.path.join(row_dir, "ros")
    # rosbag play's outgoing queue, as euroc.launch's play_queue: a fast playback puts the whole bag in flight.
    play_queue = "100000"
    launch = ["roslaunch", "-p", str(port), "toa_imu_localization", "euroc.launch", "bag:=" + bag, "headless:=true",
              "rate:=%g" % opts["rate"], "play_delay_s:=1.5", "output_dir:=" + out, "faults:=" + spec,
              "play_queue:=" + play_queue]
    log = os.path.join(row_dir, "launch.log")
    t0 = time.time()
    if not opts.get("twice"):
        rc = run_logged(launch, log, env=env)
    else:
        # The same node gets the bag twice in a row (the second play jumps the clock back: the time-jump reset).
        with open(log, "w") as f:
            p = subprocess.Popen(launch + ["play:=false"], stdout=f, stderr=subprocess.STDOUT, env=env,
                                 start_new_session=True)
            time.sleep(4.0)
            for k in range(2):
                subprocess.run(["rosbag", "play", "--clock", "--quiet", "-d", "1", "-r", "%g" % opts["rate"],
                                "--queue=" + play_queue, bag],
                               stdout=f, stderr=subprocess.STDOUT, env=env, timeout=600)
            try:
                rc = p.wait(timeout=120)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGINT)
                rc = p.wait(timeout=30)
    wall = time.time() - t0
    m = {}
    mp = os.path.join(out, "metrics.json")
    if os.path.isfile(mp):
        m = json.load(open(mp))
    r = m.get("run", {}) if m else {}
    for f in ("smoothed_tum.txt", "online_tum.txt"):
        if os.path.isfile(os.path.join(out, f)):
            shutil.copy(os.path.join(out, f), os.path.join(row_dir, f))
    dropped = None
    if r:
        dropped = int(r.get("imu_dropped", 0)) + int(r.get("toa_dropped", 0)) + int(r.get("worker_queue_dropped", 0))
    return {"exit_code": int(r["exit_code"]) if "exit_code" in r else None, "roslaunch_rc": rc,
            "dropped": dropped, "imu_dropped": r.get("imu_dropped"), "toa_dropped": r.get("toa_dropped"),
            "ranges_late": r.get("ranges_late"), "errors": int(r["errors"]) if "errors" in r else None,
            # ranges that came after their node had left the smoother's window: lost too (the node exits 1)
            "ranges_too_late": int((m.get("diagnostics") or {}).get("late_too_old") or 0) if m else None,
            # ranges of a start refused because their TOA came after the IMU since it was dropped: lost too
            "ranges_lost_at_start": int(r.get("ranges_lost_at_start") or 0) if r else None,
            "rejected_inputs": sum(m.get("rejected_inputs", {}).values()) if m else None, "wall_s": round(wall, 1),
            "ate_odometry_m": m.get("ate_odometry_m"), "odometry_latency_ms": m.get("odometry_latency_ms"),
            "worker_queue_max": r.get("worker_queue_max"), "worker_queue_dropped": r.get("worker_queue_dropped"),
            "odometry_stale": r.get("odometry_stale")}


def add_arguments(ap):
    ap.add_argument("--out", required=True)
    ap.add_argument("--quick", action="store_true", help="a few rows on 30 s of flight (~2 min)")
    ap.add_argument("--data", default=os.path.join(ROOT, "data", "euroc_V1_01_easy"))
    ap.add_argument("--report-only", action="store_true", help="rewrite the table from OUT/fault_suite.json")
    ap.add_argument("--rows", default="", help="only the rows whose name contains one of these comma-separated "
                    "strings (keep an offline row, e.g. --rows 'clean,100x')")


def run(a, eng, command):
    """The offline rows are cells of the engine (in parallel, cached); the ROS rows are real-time playbacks through
    the nodes: they run one after another on this machine, after the offline rows, never cached."""
    if a.report_only:
        write_report(a, load_json(os.path.join(a.out, "fault_suite.json")))
        return 0
    rows = QUICK if a.quick else FULL
    if a.rows:
        rows = [r for r in rows if any(k and k in r[0] for k in a.rows.split(","))]
        if not rows:
            raise UsageError("no row matches --rows %r" % a.rows)
    duration = 30 if a.quick else 0
    os.makedirs(a.out, exist_ok=True)
    bags = {}
    results = []
    t_start = time.time()
    # The offline rows first, as cells (their own folders, cached); then the ROS rows one at a time.
    offline = [(name, spec, opts) for name, path, spec, opts in rows if path == "offline"]
    ocells = [offline_row_cell(name, os.path.join(a.out, "offline_" + slug(name)), a.data, spec, opts, duration)
              for name, spec, opts in offline]
    oruns = {c.name: r for c, r in zip(ocells, run_cells(ocells, **eng))}
    for name, path, spec, opts in rows:
        row_dir = os.path.join(a.out, ("ros_" if path == "ros" else "offline_") + slug(name))
        t0 = time.time()
        if path == "offline":
            info = offline_row(row_dir, oruns[name]["exit"])
            t0 -= oruns[name]["wall_s"]
        else:
            if os.path.isdir(row_dir):
                shutil.rmtree(row_dir)
            os.makedirs(row_dir)
            print("fault_suite: %s ..." % name, flush=True)
            info = run_ros(row_dir, a.data, spec, opts, duration, bags)
        es = evaluate(a.data, os.path.join(row_dir, "smoothed_tum.txt"))
        eo = evaluate(a.data, os.path.join(row_dir, "online_tum.txt"), os.path.join(row_dir, "online_errors.csv"))
        row = {"name": name, "path": path, "fault": spec, "estimator": opts.get("estimator", "graph"),
               "rate": opts.get("rate"), "bag_played_twice": bool(opts.get("twice")),
               "ate_smoothed_m": es["ate_m"] if es else None, "ate_online_m": eo["ate_m"] if eo else None,
               "max_error_online_m": eo["max_m"] if eo else None,
               "max_error_smoothed_m": es["max_m"] if es else None,
               "outputs": {f: os.path.isfile(os.path.join(row_dir, f)) and os.path.getsize(os.path.join(row_dir, f)) > 0
                           for f in ("smoothed_tum.txt", "online_tum.txt")},
               "dir": row_dir, "time_s": round(time.time() - t0, 1)}
        row.update(info)
        end = opts.get("fault_end_s")
        if end == "last_gap":
            gaps = (row.get("faults") or {}).get("imu_gaps") or []
            if not gaps:  # ROS rows: the same spec drawn by offline_run (same seed, same windows)
                twin = [r for r in results if r["path"] == "offline" and r["fault"] == spec and r.get("faults")]
                gaps = twin[0]["faults"]["imu_gaps"] if twin else []
            end = max((g["start_s"] + g["duration_s"] for g in gaps), default=None)
        row["fault_end_s"] = end
        results.append(row)
    # The fault windows' origin (the first ground-truth pose), as offline_run reports it.
    t_gt0 = next((r["faults"]["t0_s"] for r in results if r.get("faults")), None)
    if t_gt0 is None:
        raise ExperimentError("no offline row reported the flight's start (faults.t0_s)")
    # Recovery against the clean row of the same path.
    for row in results:
        row["recovery_s"] = None
        if row["fault_end_s"] is None:
            continue
        clean = [r for r in results if r["path"] == row["path"] and not r["fault"] and not r["bag_played_twice"]
                 and r["estimator"] == row["estimator"] and (r["path"] == "offline" or r["rate"] == row["rate"])]
        if not clean:
            clean = [r for r in results if r["path"] == row["path"] and not r["fault"] and r["estimator"] == "graph"
                     and not r["bag_played_twice"]]
            if row["estimator"] != "graph":
                clean = []
        if not clean:
            row["recovery_note"] = "no clean run of this estimator and path"
            continue
        rec = recovery(per_pose(os.path.join(row["dir"], "online_errors.csv")),
                       per_pose(os.path.join(clean[0]["dir"], "online_errors.csv")), t_gt0 + row["fault_end_s"])
        row["recovery_s"] = None if rec is None else round(rec, 3)
        row["recovered"] = rec is not None
    write_report(a, {"data": a.data, "radio": " ".join(RADIO), "quick": a.quick, "duration_s": duration or None,
           "recovery_definition": __doc__.split("Recovery time")[1].strip(), "wall_s": round(time.time() - t_start, 1),
           "rows": results})
    return 0


def write_report(a, doc):
    results = doc["rows"]
    with open(os.path.join(a.out, "fault_suite.json"), "w") as f:
        json.dump(doc, f, indent=1)
    head = ("| row | path | fault spec | ATE smoothed [m] | ATE online [m] | ATE odometry [m] | max error online [m] | "
            "recovery [s] | dropped msgs | errors | exit code |")
    lines = [head, "|" + "---|" * 11]
    for r in results:
        rec = fmt(r["recovery_s"], 1) if r["fault_end_s"] is not None else ""
        if r["fault_end_s"] is not None and r["recovery_s"] is None:
            rec = "n/a" if r.get("recovery_note") else "not recovered"
        lines.append("| %s | %s | `%s` | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            r["name"], r["path"] if r["path"] == "offline" else "ROS %gx" % r["rate"], r["fault"] or "-",
            fmt(r["ate_smoothed_m"]), fmt(r["ate_online_m"]), fmt(r.get("ate_odometry_m")),
            fmt(r["max_error_online_m"]), rec, fmt(r["dropped"]),
            fmt(r["errors"]), fmt(r["exit_code"])))
    table = "\n".join(lines)
    with open(os.path.join(a.out, "fault_suite.md"), "w") as f:
        f.write("# Fault suite (%s)\n\n%s\n" % ("quick, 30 s" if a.quick else "V1_01, whole flight", table))
    print(table)
    print("fault_suite: %d rows in %.0f s; %s/fault_suite.{json,md}" % (len(results), doc["wall_s"], a.out))

