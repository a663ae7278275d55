#!/usr/bin/env bash
# Bag regression: the first 30 s of EuRoC V1_01 (or a synthetic flight if the data is absent) written as a bag,
# both nodes under roslaunch with rosbag play at 4x; the ROS run's smoothed ATE must be below the tolerance and
# its trajectory the offline runner's on the same data: both feed pipeline::InputSequencer the same stream (the
# offline runner in bag order), so they agree by construction.
# TIL_REGRESSION_DURATION=S (default 30) sets the length, 0 the whole flight; TIL_BAG_RATE the playback rate.
# At 100x and more (ctest test_ros_fast_playback: 1000x, faster than rosbag reads the bag) the TOA generator falls
# behind the IMU in wall time; the run must still lose nothing, exit 0 and give the offline ATE within 1.5x (issue
# target), and the offline runner's trajectory exactly when no range came late (docs/ros.md, "Lossless fast
# playback"). The IMU-rate odometry is not compared there: most samples are more than max_horizon_s past the
# newest estimate then, and are not published.
set -eo pipefail
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:${PATH}" PYENV_VERSION=system
here=$(cd "$(dirname "$0")/../.." && pwd)
: "${TIL_BUILD_DIR:=$here/build}"
source "$TIL_BUILD_DIR/devel/setup.bash"
source "$here/scripts/lib/common.sh"
source "$here/scripts/lib/ros.sh"
bin="$TIL_BUILD_DIR/devel/lib/toa_imu_localization"
tmp=$(mktemp -d)
trap '[ -n "${TIL_KEEP_TMP:-}" ] || rm -rf "$tmp"' EXIT; echo "work dir $tmp"
data="${TIL_EUROC_DIR:-$here/data/euroc_V1_01_easy}"
tol=0.25  # m: V1_01, 5 BSs, mmMAGIC paper mode over 30 s gives ~0.1 m
if [ ! -f "$data/imu0.csv" ] && [ ! -d "$data/mav0" ]; then
  echo "EuRoC data not found at $data: using a synthetic flight"
  "$bin/make_synthetic" --out "$tmp/data" --duration 30 >/dev/null
  data="$tmp/data"
fi
dur="${TIL_REGRESSION_DURATION:-30}"
# The bag and the offline run cut the flight the same way (duration from the first ground-truth pose).
"$bin/euroc_to_bag" "$data" "$tmp/test.bag" --duration "$dur"
# The offline run as the ROS node runs the graph (config/estimator.yaml's bounded window and refine_history).
node=$(PYTHONPATH="$here/python" /usr/bin/python3 -m til_experiment.common)  # e.g. --set smoother_window_s=5.0 ...
"$bin/offline_run" --data "$data" --duration "$dur" --scenario mmmagic_indoor_los --mode paper --num-bs 5 --seed 1 \
  $node --out "$tmp/offline" --quiet
til_private_master
roslaunch -p "$TIL_ROS_PORT" toa_imu_localization euroc.launch bag:="$tmp/test.bag" headless:=true rate:="${TIL_BAG_RATE:-4}" \
  play_delay_s:=1.5 output_dir:="$tmp/ros" >"$tmp/launch.log" 2>&1 || true
grep -E "^(estimator_node:|ATE)" "$tmp/launch.log" || { tail -40 "$tmp/launch.log"; exit 1; }
PYTHONPATH="$here/python" /usr/bin/python3 - "$tmp" "$tol" "$dur" "${TIL_BAG_RATE:-4}" "$here" <<'PY'
import json, sys, math
from til_experiment.common import read_tum_positions as load
tmp, tol, dur, rate = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
fast = rate >= 100
ros = json.load(open(tmp + "/ros/metrics.json"))
off = json.load(open(tmp + "/offline/metrics.json"))
def rms_of(name):
    a, b = load(tmp + "/ros/" + name), load(tmp + "/offline/" + name)
    common = sorted(set(a) & set(b))
    r = math.sqrt(sum(sum((x - y) ** 2 for x, y in zip(a[t], b[t])) for t in common) / max(1, len(common)))
    return r, len(common), len(a), len(b)
rs, ns, na, nb = rms_of("smoothed_tum.txt")
ro, no, _, _ = rms_of("online_tum.txt")
print("ROS ATE smoothed %.4f m online %.4f m; offline %.4f m / %.4f m" % (
      ros["ate_smoothed_m"], ros["ate_online_m"], off["ate_smoothed_m"], off["ate_online_m"]))
print("ROS vs offline: smoothed %d/%d/%d nodes (common/ROS/offline), RMS position difference %.3e m; online %d, %.3e m"
      % (ns, na, nb, rs, no, ro))
print("dropped messages: IMU %d, TOA %d; TOA after toa_wait_s: %d ranges; errors %d" % (ros["run"]["imu_dropped"],
      ros["run"]["toa_dropped"], ros["run"].get("ranges_late", -1), ros["run"].get("errors", -1)))
# 1e-6 m: the same input stream gives the same arithmetic; what is left is the Vicon marker round trip of the bag
# (1e-12 m) and the TUM files' printed digits. A run where the TOA arrived after toa_wait_s (ranges_late), or a
# dropped message, differs by millimetres and fails.
min_nodes = 290 if dur == 30 else 1000
run = ros["run"]
lossless = run["imu_dropped"] == 0 and run["toa_dropped"] == 0 and run.get("worker_queue_dropped", 1) == 0 \
    and run.get("errors", 1) == 0 and run.get("exit_code", 1) == 0
same = rs < 1e-6 and ro < 1e-6
ok = ros["ate_smoothed_m"] < tol and ns == na == nb and ns >= min_nodes and lossless
if not fast:
    ok = ok and same and run.get("ranges_late", 1) == 0
else:
    # A generator stalled for toa_wait_s of wall time (a very busy machine) lets the samples go without their
    # epochs: then ranges come late, and the graph still uses them (the ATE bound); otherwise the input is the bag
    # order's, and so is every number.
    within = ros["ate_smoothed_m"] <= 1.5 * off["ate_smoothed_m"] and ros["ate_online_m"] <= 1.5 * off["ate_online_m"]
    print("fast playback (%gx): lossless %s, ATE within 1.5x of offline %s, late ranges %d, identical %s" % (
          rate, lossless, within, run.get("ranges_late", -1), same))
    ok = ok and within and (same or run.get("ranges_late", 0) > 0)
# The callbacks may take the configured real-time priority (config/estimator.yaml; 10 by default) where this machine permits
# SCHED_FIFO (probed in a child process), and the run says so (run.callback_realtime_priority); they take it only
# while the IMU arrives at real time (at most 1.5x the wall clock): at this test's 4x or 1000x never
# (run.callback_realtime_fraction, of the IMU callbacks).
import os
def fifo_permitted():
    pid = os.fork()
    if pid == 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
            os._exit(0)
        except OSError:
            os._exit(1)
    return os.waitpid(pid, 0)[1] == 0
import re
conf = int(re.search(r"^callback_realtime_priority:\s*(\d+)", open(sys.argv[5] + "/config/estimator.yaml").read(),
                     re.M).group(1))
want_prio = conf if conf > 0 and fifo_permitted() else 0
print("callbacks' real-time priority: %r (this machine permits SCHED_FIFO: %s)" % (
      run.get("callback_realtime_priority"), want_prio > 0))
if run.get("callback_realtime_priority") != want_prio:
    print("the callbacks' priority is not the configured one the machine permits (%d)" % want_prio)
    ok = False
print("IMU callbacks at the real-time priority: %r" % run.get("callback_realtime_fraction"))
if rate >= 2 and run.get("callback_realtime_fraction") != 0:
    print("the callbacks took the real-time priority at %gx" % rate)
    ok = False
# The run report holds the same evaluation record as offline_run (eval::evaluationRecord), consistent with its ATE.
ev = ros.get("evaluation") or {}
if set(ev) != set(off["evaluation"]) or not math.isclose(ev.get("ate_m", -1), ros["ate_smoothed_m"], abs_tol=1e-12):
    print("run report evaluation record differs from offline_run's: %r" % sorted(ev))
    ok = False
# One writer (eval/run_report.h): the ROS metrics.json has offline_run's keys but those naming an offline run's
# inputs and the graph's deployment estimates, plus its own "run" and "odometry_latency_ms".
OFFLINE_ONLY = {"data", "bs_file", "num_bs", "range_sigma_m", "seed", "range_source", "faults",
                "range_bias_estimates_m", "bs_position_estimates", "nlos_detection"}
# The graph's counts are the same numbers in both (the estimator's own diagnostics in the ROS record).
counts = ("num_nodes", "num_range_factors", "updates_damped", "updates_failed")
if set(ros) != (set(off) - OFFLINE_ONLY) | {"run", "odometry_latency_ms"} or ros["estimator"] != "graph" \
        or any(ros[k] != off[k] for k in counts) \
        or ros["final_refinement"]["iterations"] != off["final_refinement"]["iterations"]:
    print("ROS metrics.json keys differ from offline_run's: missing %s, unexpected %s; estimator %r, nodes %r / %r" % (
          sorted(set(off) - OFFLINE_ONLY - set(ros)), sorted(set(ros) - set(off) - {"run", "odometry_latency_ms"}),
          ros.get("estimator"), ros.get("num_nodes"), off["num_nodes"]))
    print("counts ROS / offline: %s; refinement iterations %r / %r" % (
          [(k, ros.get(k), off[k]) for k in counts], ros["final_refinement"], off["final_refinement"]))
    ok = False
# The IMU-rate odometry: one message per IMU sample from the start on, as offline_run's odometry_tum.txt. Its
# anchors come from a worker thread, so a sample that arrives before the worker has finished the update before it
# uses the previous node (157 of 5960 samples at 4x when measured, RMS 0.011 m): the ATE agrees within 5 %, not
# exactly. The first anchor (the initial state) reaches the callback once the worker has initialised: the ROS run
# may miss the first few samples (1 when measured; 1 % allowed).
# A sample more than max_horizon_s past the newest estimate gets no odometry (run.odometry_stale: the worker that
# far behind, e.g. slow to start on a busy machine): counted with the published ones.
stale = int(run.get("odometry_stale", 0))
print("odometry: %d samples stale" % stale)
if not fast:
    oa, ob = load(tmp + "/ros/odometry_tum.txt"), load(tmp + "/offline/odometry_tum.txt")
    lat = ros.get("odometry_latency_ms") or {}
    print("odometry: ROS %d poses, ATE %.4f m; offline %d poses, ATE %.4f m; latency p50 %.3f p99 %.3f max %.3f ms" % (
          len(oa), ros["ate_odometry_m"], len(ob), off["ate_odometry_m"], lat.get("p50", -1), lat.get("p99", -1),
          lat.get("max", -1)))
    if abs(len(oa) + stale - len(ob)) > 0.01 * len(ob) or lat.get("count") != len(oa) or \
            abs(ros["ate_odometry_m"] - off["ate_odometry_m"]) > 0.05 * off["ate_odometry_m"]:
        print("odometry differs from offline_run's")
        ok = False
sys.exit(0 if ok else 1)
PY
