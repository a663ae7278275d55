#!/usr/bin/env bash
# The key sets of the JSON files users script: offline_run's metrics.json (graph and a baseline), timing.json and
# problem/problem.json, and evaluate's output. Keys may be added (update the lists here and the docs); one that
# disappears or is renamed fails this test. Runs on 10 s of the embedded synthetic flight (no dataset needed).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
tools=${TIL_BUILD_DIR:-$root/build}/devel/lib/toa_imu_localization
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "test_output_keys: FAIL: $*" >&2; exit 1; }

"$tools/offline_run" --duration 10 --out "$tmp/graph" --quiet || fail "offline_run (graph)"
"$tools/offline_run" --duration 10 --out "$tmp/graph_bias" --quiet --set range_bias_model=random_walk \
  || fail "offline_run (graph, range_bias_model=random_walk)"
"$tools/offline_run" --duration 10 --estimator multilateration --out "$tmp/ml" --quiet 2>/dev/null \
  || fail "offline_run --estimator multilateration"
"$tools/evaluate" --gt "$tmp/graph/data" --est "$tmp/graph/smoothed_tum.txt" --out "$tmp/eval.json" >/dev/null \
  || fail "evaluate"

# A UTIL UWB flight adds "airborne_s" and "uwb" (docs/util_uwb.md); checked when the data is there (not part of the
# repository), with a printed SKIP otherwise.
source "$root/test/scripts/util_uwb_data.sh"
if [ -n "$util_dir" ]; then
  "$tools/offline_run" --data "$util_dir/flight_twr_obs1" --config "$root/config/util_uwb.yaml" --duration 10 \
    --out "$tmp/util" --quiet 2>/dev/null || fail "offline_run (UTIL UWB)"
else
  echo "test_output_keys: SKIP the UTIL UWB keys: no data (TIL_UTIL_UWB_DIR or ../shared/data/util_uwb)"
fi

/usr/bin/python3 - "$tmp" <<'PY'
import json, math, os, sys
tmp = sys.argv[1]
def load(p):
    return json.load(open(os.path.join(tmp, p)))
RECORD = ["ate_m", "rmse_xyz_m", "mean_m", "median_m", "max_m", "horizontal_error_m", "vertical_error_m", "rot_rmse_deg", "rot_rmse_roll_pitch_deg",
          "rot_rmse_yaw_deg", "rot_max_deg", "rpe_consecutive", "rpe_1s", "count", "est_poses", "unmatched", "aligned",
          "association", "max_dt_s"]
METRICS = ["estimator", "data", "bs_file", "num_bs", "range_sigma_m", "seed", "range_source", "num_nodes", "num_range_factors",
           "ate_smoothed_m", "ate_online_m", "ate_odometry_m", "rmse_xyz_smoothed_m", "rmse_xyz_online_m", "max_error_smoothed_m",
           "timing_ms", "timing_total_s", "step_timing_ms", "online_duration_s", "reeliminated_groups", "relinearized_variables", "final_refinement",
           "updates_damped", "updates_failed", "rejected_inputs", "has_orientation", "evaluation",
           "evaluation_online", "diagnostics", "cpu_s", "max_rss_kb", "ranges_skipped_gt_gap", "faults", "integrity", "run"]
fails = []
def same(what, got, want):
    if set(got) != set(want):
        fails.append("%s: missing %s, unexpected %s" % (what, sorted(set(want) - set(got)), sorted(set(got) - set(want))))
for run in ("graph", "ml"):
    m = load(run + "/metrics.json")
    # The graph's own estimates of the deployment (docs/measurement_models.md).
    same(run + "/metrics.json", m, METRICS + (["range_bias_estimates_m", "bs_position_estimates", "nlos_detection"]
                                              if run == "graph" else []))
    same(run + " timing_ms", m["timing_ms"], ["mean", "median", "p95", "max"])
    same(run + " final_refinement", m["final_refinement"], ["iterations", "time_ms"])
    same(run + " run", m["run"], ["errors", "failed"])
    same(run + " faults", m["faults"], ["spec", "imu_removed", "imu_swapped", "gt_removed", "ranges_outlier",
                                        "ranges_outage", "imu_gaps", "t0_s"])
    same(run + " evaluation", m["evaluation"], RECORD)
    same(run + " evaluation rpe_consecutive", m["evaluation"]["rpe_consecutive"], ["trans_m", "rot_deg", "count"])
    t = load(run + "/timing.json")
    same(run + "/timing.json", t, ["per_update_ms", "per_step_ms", "mean_ms", "median_ms", "p95_ms", "max_ms", "total_s"]
         + (["per_update_groups", "per_update_relinearized"] if run == "graph" else []))
    # The graph's work per update: one entry per update, and the statistics of metrics.json are theirs.
    if run == "graph":
        n = len(t["per_update_ms"])
        if len(t["per_update_groups"]) != n or len(t["per_update_relinearized"]) != n or n < 100:
            fails.append("graph/timing.json: %d updates, %d group counts, %d relinearisation counts"
                         % (n, len(t["per_update_groups"]), len(t["per_update_relinearized"])))
        elif max(t["per_update_groups"]) != m["reeliminated_groups"]["max"]:
            fails.append("graph/timing.json: most groups %s, metrics.json %s"
                         % (max(t["per_update_groups"]), m["reeliminated_groups"]["max"]))
same("problem.json", load("graph/problem/problem.json"),
     ["gravity_mps2", "imu", "base_stations", "bs_prior_sigma_m", "initial", "prior_sigmas", "solver",
      "format_version", "lever_arm_body_m", "range_bias", "clock", "range_robust_kernel"])
same("problem.json base_stations[0]", load("graph/problem/problem.json")["base_stations"][0], ["id", "p", "prior_sigma_m", "fixed"])
same("problem.json range_bias", load("graph/problem/problem.json")["range_bias"],
     ["model", "prior_sigma_m", "walk_m_per_sqrt_s", "tau_s", "mean_sigma_m"])
same("problem.json clock", load("graph/problem/problem.json")["clock"],
     ["model", "offset_psd", "drift_psd", "prior_offset_sigma_m", "prior_drift_sigma_mps"])
same("problem.json initial", load("graph/problem/problem.json")["initial"],
     ["t_s", "q_wxyz", "p", "v", "bias_gyro", "bias_acc"])
g = load("graph/metrics.json")
same("graph bs_position_estimates", g["bs_position_estimates"], [str(i) for i in range(1, g["num_bs"] + 1)])
for k, v in g["bs_position_estimates"].items():
    same("graph bs_position_estimates " + k, v, ["position_m", "deployed_m", "shift_m"])
if g["range_bias_estimates_m"] != {}:
    fails.append("range_bias_estimates_m without range_bias_model: %r" % g["range_bias_estimates_m"])
# NLOS detection (docs/measurement_models.md): Gaussian ranges carry no LOS truth, so nothing is counted and
# precision / recall are null.
NLOS = ["ranges_with_truth", "true_positive", "false_positive", "false_negative", "true_negative", "precision", "recall"]
same("graph nlos_detection", g["nlos_detection"], NLOS + ["online"])
same("graph nlos_detection online", g["nlos_detection"]["online"], NLOS)
for d in (g["nlos_detection"], g["nlos_detection"]["online"]):
    if d["ranges_with_truth"] != 0 or d["precision"] is not None or d["recall"] is not None:
        fails.append("nlos_detection without LOS truth: %r" % d)
gb = load("graph_bias/metrics.json")
same("graph_bias range_bias_estimates_m", gb["range_bias_estimates_m"], [str(i) for i in range(1, gb["num_bs"] + 1)])
ev = load("eval.json")
same("evaluate's output", ev, RECORD)
# The same numbers whichever tool wrote them: evaluate on offline_run's smoothed_tum.txt (9-digit TUM text) agrees
# with offline_run's own record to 1e-6 m (the rounding of the written positions is 1e-9 m).
g = load("graph/metrics.json")
if not math.isclose(ev["ate_m"], g["evaluation"]["ate_m"], abs_tol=1e-6):
    fails.append("evaluate ATE %r != metrics.json evaluation ATE %r" % (ev["ate_m"], g["evaluation"]["ate_m"]))
if not math.isclose(g["ate_smoothed_m"], g["evaluation"]["ate_m"], abs_tol=1e-12):
    fails.append("ate_smoothed_m %r != evaluation.ate_m %r" % (g["ate_smoothed_m"], g["evaluation"]["ate_m"]))
# The IMU-rate odometry: the graph's is a number with its TUM file beside it (one pose per IMU sample after the
# start), the filters' null.
if not isinstance(g["ate_odometry_m"], float) or not os.path.exists(os.path.join(tmp, "graph/odometry_tum.txt")):
    fails.append("graph ate_odometry_m %r or odometry_tum.txt missing" % g["ate_odometry_m"])
elif sum(1 for _ in open(os.path.join(tmp, "graph/odometry_tum.txt"))) < 10 * 200 - 100:
    fails.append("odometry_tum.txt: fewer poses than IMU samples after the start")
if load("ml/metrics.json")["ate_odometry_m"] is not None:
    fails.append("multilateration ate_odometry_m is not null")
# multilateration has no attitude: every rotation entry of its record is null, positions are numbers.
if os.path.exists(os.path.join(tmp, "util")):
    u = load("util/metrics.json")
    same("util/metrics.json", u, METRICS + ["airborne_s", "uwb", "range_bias_estimates_m", "bs_position_estimates",
                                            "nlos_detection"])
    if u["nlos_detection"]["ranges_with_truth"] != 0 or u["nlos_detection"]["precision"] is not None:
        fails.append("util nlos_detection: recorded ranges carry no LOS truth: %r" % u["nlos_detection"])
    same("util uwb", u["uwb"], ["measurements", "heights", "ranges", "range_bias_applied", "groundtruth_latency_s", "rows_skipped"])
    # The shipped UWB settings self-initialise and keep an integrity state (docs/util_uwb.md).
    same("util integrity", u["integrity"], ["time_s", "alarms", "final_state", "ever_ok", "reinitialisations",
                                            "suspect_stations", "excluded_stations", "heading_determined", "ok_fraction_airborne",
                                            "errors_over_1m", "unflagged_errors_over_1m"])
    same("util integrity time_s", u["integrity"]["time_s"], ["ok", "degraded", "lost"])
    if not os.path.exists(os.path.join(tmp, "util", "integrity.csv")):
        fails.append("util: no integrity.csv")
    if len(u["airborne_s"]) != 2 or not u["airborne_s"][0] < u["airborne_s"][1]:
        fails.append("util airborne_s: %r" % u["airborne_s"])
ml = load("ml/metrics.json")["evaluation"]
if ml["rot_rmse_deg"] is not None or ml["rpe_consecutive"]["rot_deg"] is not None or ml["ate_m"] is None:
    fails.append("multilateration record: %r" % ml)
for f in fails:
    print("test_output_keys: FAIL: " + f, file=sys.stderr)
sys.exit(1 if fails else 0)
PY
echo "test_output_keys: ok"
