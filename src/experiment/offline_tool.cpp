// scripts/offline_run as a library (offline_tool.h): the flight, its ranges and the estimator from the command
// line, one run, the outputs by eval/run_report.h and the exit code. Nothing here starts another process: GTSAM's
// solve is scripts/offline_run's step between two calls of the tool.
#include "toa_imu_localization/experiment/offline_tool.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>

#include "toa_imu_localization/common/machine_info.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/eval/report.h"
#include "toa_imu_localization/eval/run_report.h"
#include "toa_imu_localization/estimation/problem_writer.h"
#include "toa_imu_localization/estimation/stream_estimators.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/io/json_io.h"
#include "toa_imu_localization/sim/synthetic.h"

namespace til {
namespace pipeline {

namespace fs = std::filesystem;
using eval::positionErrorsOrNan;

namespace {

// What the trajectories are evaluated against: the whole ground truth with nearest-pose association (EuRoC and
// synthetic flights, as the paper), or a UTIL flight's airborne part with interpolated ground truth.
struct EvalSetup {
  Trajectory gt;
  eval::AssociationOptions ao;  // nearest ground-truth pose within 20 ms by default
  double faults_t0_s = 0.0;     // the fault windows' origin: the first ground-truth pose of the run's data
  Json extra = Json::object();  // more metrics.json keys (UTIL: airborne_s, uwb)
};

// metrics.json "faults": the spec as text, the counts and every IMU gap applied (relative to the first
// ground-truth pose, t0_s; the windows scripts/fault_suite measures recovery from).
Json faultsJson(const FaultSpec& spec, const FaultCounts& c, double t0_s) {
  Json gaps = Json::array();
  for (const auto& w : c.imu_gaps) gaps.push_back({{"start_s", jsonNumber(w.start_s)}, {"duration_s", jsonNumber(w.duration_s)}});
  return {{"spec", spec.str()},
          {"imu_removed", c.imu_removed},
          {"imu_swapped", c.imu_swapped},
          {"gt_removed", c.gt_removed},
          {"ranges_outlier", c.ranges_outlier},
          {"ranges_outage", c.ranges_outage},
          {"imu_gaps", gaps},
          {"t0_s", jsonNumber(t0_s)}};
}

// The report of a run of a: what it was (data, deployment, ranges, faults), then ev's keys, then the run's own.
struct Report {
  RunRecord rec;
  Json extra = Json::object();  // the run's own keys (the graph's deployment estimates, gtsam_factorization, ...)
};

void writeReport(const OfflineToolArgs& a, const std::string& data_desc, const EvalSetup& ev, const Json& faults,
                 Report r) {
  r.rec.groundtruth = ev.gt;
  ReportOptions ro;
  ro.association = ev.ao;
  ro.extra = {{"data", data_desc},
              {"bs_file", a.bs_file},
              {"num_bs", a.num_bs},
              {"range_sigma_m", a.sigma},
              {"seed", a.seed},
              {"range_source", a.scenario.empty()
                                   ? std::string("gaussian") + (a.mtype.empty() || a.mtype == "toa" ? "" : "/" + a.mtype)
                                   : a.scenario + "/" + a.mode},
              {"faults", faults}};
  ro.extra.update(ev.extra);
  ro.extra.update(r.extra);
  writeRunReport(a.out, r.rec, ro);
}

// The console summary of a baseline's (or GTSAM's) run.
void printBaselineSummary(const OfflineToolArgs& a, const EvalSetup& ev, const RunRecord& r) {
  if (a.quiet) return;
  eval::PositionErrors es, eo;
  if (!ev.gt.empty() && !r.smoothed.empty()) es = positionErrorsOrNan(r.smoothed, ev.gt, ev.ao);
  if (!ev.gt.empty() && !r.online.empty()) eo = positionErrorsOrNan(r.online, ev.gt, ev.ao);
  const RunSummary st = summarize(r);
  std::printf("%s: %zu updates\n", r.estimator.c_str(), r.update_ms.size());
  if (es.count == 0)
    std::printf("ATE n/a (no estimated pose matches the ground truth)\n");
  else
    std::printf("ATE %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n", es.ate_rmse_m, es.rmse_xyz_m.x(), es.rmse_xyz_m.y(),
                es.rmse_xyz_m.z());
  if (eo.count > 0) std::printf("ATE online %.4f m\n", eo.ate_rmse_m);
  std::printf("update time: mean %.3f ms, median %.3f ms, p95 %.3f ms, max %.3f ms, total %.3f s\n", st.timing_mean_ms,
              st.timing_median_ms, st.timing_p95_ms, st.timing_max_ms, st.timing_total_s);
  size_t rej = 0;
  for (const auto& kv : r.rejected) rej += kv.second;
  std::printf("rejected inputs / faults: %zu; results in %s\n", rej, a.out.c_str());
}

// The console summary of the graph's run.
void printGraphSummary(const OfflineToolArgs& a, const EvalSetup& ev, const OfflineResult& res, const RunRecord& r) {
  if (a.quiet) return;
  const RunSummary st = summarize(r);
  std::printf("nodes %zu, range factors %zu\n", res.num_nodes, res.num_range_factors);
  if (!r.integrity.empty()) {
    const auto is = summarizeIntegrity(r.integrity, res.online.empty() ? 0.0 : res.online.back().t_s);
    std::printf("integrity: ok %.1f s, degraded %.1f s, lost %.1f s; %zu alarm(s), %zu re-initialisation(s), "
                "final %s\n", is.time_s.at("ok"), is.time_s.at("degraded"), is.time_s.at("lost"), is.alarms,
                res.reinitialisations, is.final_state.c_str());
  }
  if (ev.gt.empty()) {
    std::printf("no ground truth: not evaluated; results in %s\n", a.out.c_str());
    return;
  }
  const auto es = positionErrorsOrNan(res.smoothed, ev.gt, ev.ao);
  const auto eo = positionErrorsOrNan(res.online, ev.gt, ev.ao);
  std::printf("ATE smoothed %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n", es.ate_rmse_m, es.rmse_xyz_m.x(),
              es.rmse_xyz_m.y(), es.rmse_xyz_m.z());
  std::printf("ATE online   %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n", eo.ate_rmse_m, eo.rmse_xyz_m.x(),
              eo.rmse_xyz_m.y(), eo.rmse_xyz_m.z());
  if (!res.odometry.empty())
    std::printf("ATE odometry %.4f m  (IMU rate, %zu poses)\n", positionErrorsOrNan(res.odometry, ev.gt, ev.ao).ate_rmse_m,
                res.odometry.size());
  std::printf("update time: mean %.3f ms, median %.3f ms, p95 %.3f ms, max %.3f ms, total %.3f s\n", st.timing_mean_ms,
              st.timing_median_ms, st.timing_p95_ms, st.timing_max_ms, st.timing_total_s);
  if (res.batch_ran)
    std::printf("batch check (%s): position RMS diff %.2e m, rotation RMS diff %.2e deg\n", res.batch_status.c_str(),
                res.batch_pos_rms_diff_m, res.batch_rot_rms_diff_deg);
  size_t rej = 0;
  for (const auto& kv : res.rejected) rej += kv.second;
  std::printf("rejected inputs: %zu; results in %s\n", rej, a.out.c_str());
}

// Exit code of a finished run: 1 (with the reason on stderr) when it is no result (noResultReason): the outputs
// are written, but there is no result.
int evaluatedExitCode(const EvalSetup& ev, const RunRecord& r) {
  const std::string why = noResultReason(r, ev.gt, ev.ao);
  if (why.empty()) return 0;
  std::cerr << "offline_run: error: " << why << "\n";
  return 1;
}

// The report of GTSAM iSAM2's estimate (a.gtsam_result: tools/gtsam_isam2.py's outputs) for the problem of the
// graph's run into a.out, whose metrics.json gives the inputs rejected on the way to that problem.
Report gtsamReport(const OfflineToolArgs& a, Json* faults) {
  const std::string graph_path = a.out + "/metrics.json";
  const Json graph = readJsonFile(graph_path);
  if (!graph.is_object() || graph.value("estimator", "") != "graph")
    throw std::runtime_error("--gtsam-result: " + graph_path + " is not the report of the graph's run on this flight");
  Report g;
  RunRecord& r = g.rec;
  r.estimator = "gtsam";
  for (const auto& kv : graph.at("rejected_inputs").items()) r.rejected[kv.key()] = kv.value().get<size_t>();
  r.epochs_skipped_gt_gap = graph.at("ranges_skipped_gt_gap").get<size_t>();
  *faults = graph.at("faults");
  const std::string dir = a.gtsam_result;
  r.smoothed = readTrajectory(dir + "/estimate_tum.txt");
  r.online = readTrajectory(dir + "/online_tum.txt");
  const std::string timing_path = dir + "/timing.json";
  const Json timing = readJsonFile(timing_path);
  if (!timing.is_object() || !timing.contains("per_update_ms") || !timing["per_update_ms"].is_array())
    throw std::runtime_error(timing_path + ": no \"per_update_ms\" list");
  for (const auto& v : timing["per_update_ms"]) {
    if (!v.is_number()) throw std::runtime_error(timing_path + ": \"per_update_ms\" holds a non-number: " + v.dump());
    r.update_ms.push_back(v.get<double>());
  }
  const bool failed = timing.contains("failed") && timing["failed"].is_boolean() && timing["failed"].get<bool>();
  const std::string fact = timing.value("factorization", "");
  r.num_nodes = r.smoothed.size();
  r.diagnostics["failed"] = failed ? 1.0 : 0.0;
  r.diagnostics["cholesky_threw"] = fact == "QR" ? 1.0 : 0.0;
  // The solver's process alone (gtsam_isam2.py's own getrusage).
  r.cpu_s = timing.value("cpu_s", 0.0);
  r.max_rss_kb = timing.value("max_rss_kb", 0L);
  g.extra["gtsam_factorization"] = fact;
  return g;
}

MeasurementType mtypeOf(const OfflineToolArgs& a) {
  MeasurementType t = MeasurementType::kToa;
  if (!a.mtype.empty()) parseMeasurementType(a.mtype, &t);  // checked by parseOfflineToolArgs
  return t;
}

// Gaussian ranges of another measurement type, from the TOA ranges of gaussianRangeSource (same draws): a TDOA of
// each station but the first against the first station of the epoch (d_bs - d_ref, the convention of types.h), or a
// pseudorange rho = d + c dt(t) with c dt(t) = offset + drift (t - t_first) (the clock model of
// docs/measurement_models.md, without its process noise).
RangeSource asMeasurementType(RangeSource toa, MeasurementType type, double offset_m,
                                        double drift_mps) {
  if (type == MeasurementType::kToa) return toa;
  return [=](const Trajectory& gt, const std::vector<double>& epochs, const std::vector<StationConfig>& stations) {
    std::vector<RangeMeasurement> in = toa(gt, epochs, stations), out;
    if (in.empty()) return out;
    if (type == MeasurementType::kPseudorange) {
      const double t0 = in.front().t_s;
      for (auto r : in) {
        r.type = MeasurementType::kPseudorange;
        r.range_m += offset_m + drift_mps * (r.t_s - t0);
        out.push_back(r);
      }
      return out;
    }
    const int ref_id = stations.front().bs.id;
    for (size_t i = 0; i < in.size();) {  // gaussianRangeSource: the ranges of one epoch are consecutive
      size_t j = i;
      while (j < in.size() && in[j].t_s == in[i].t_s) ++j;
      const RangeMeasurement* ref = nullptr;
      for (size_t k = i; k < j; ++k)
        if (in[k].bs_id == ref_id) ref = &in[k];
      for (size_t k = i; ref && k < j; ++k) {
        if (in[k].bs_id == ref_id) continue;
        RangeMeasurement r = in[k];
        r.type = MeasurementType::kTdoa;
        r.ref_bs_id = ref_id;
        r.range_m = in[k].range_m - ref->range_m;
        r.true_range_m = in[k].true_range_m - ref->true_range_m;
        r.sigma_m = std::hypot(in[k].sigma_m, ref->sigma_m);
        out.push_back(r);
      }
      i = j;
    }
    return out;
  };
}

// The stations of a deployment the command line chooses: --bs-ids, or the first --num-bs (all by default).
std::vector<StationConfig> stationsOf(const OfflineToolArgs& a, const std::vector<StationConfig>& all,
                                      const std::string& source) {
  if (!a.bs_ids.empty()) {
    try {
      return stationsWithIds(all, a.bs_ids, source);
    } catch (const ConfigError& e) {
      throw UsageError(std::string("--bs-ids: ") + e.what());
    }
  }
  try {
    return firstStations(all, a.num_bs, source);
  } catch (const ConfigError& e) {
    throw ConfigError(std::string("--num-bs ") + e.what());
  }
}

// The flight of a into *data, its description, the stations and recorded ranges into *opt, what it is evaluated
// against into *ev. UTIL UWB folders: docs/util_uwb.md.
std::string loadFlight(OfflineToolArgs& a, Dataset* data, OfflineOptions* opt, EvalSetup* ev) {
  std::string data_desc;
  bool util = false;
  if (a.data.empty()) {
    synthetic::FlightOptions fo;
    fo.seed = a.seed;
    if (!(a.imu_noise_scale > 0.0) || !std::isfinite(a.imu_noise_scale))
      throw std::invalid_argument("--imu-noise-scale must be positive and finite");
    fo.noise.gyro_noise_density *= a.imu_noise_scale;
    fo.noise.acc_noise_density *= a.imu_noise_scale;
    fo.noise.gyro_random_walk *= a.imu_noise_scale;
    fo.noise.acc_random_walk *= a.imu_noise_scale;
    const auto flight = synthetic::generateFlight(fo);
    synthetic::writeFlight(a.out + "/data", flight);
    *data = flight.dataset;
    data_desc = "synthetic flight (seed " + std::to_string(a.seed) + ", " + a.out + "/data)";
  } else {
    if (a.imu_noise_scale != 1.0) throw std::invalid_argument("--imu-noise-scale applies to the synthetic flight only");
    util = findDataset(a.data).layout == DatasetLayout::kUtilUwb;
    if (!util) *data = loadDataset(a.data);
    data_desc = a.data;
  }
  if (util && !a.true_bs_file.empty())
    throw std::invalid_argument("--true-bs-file: " + a.data + " has recorded ranges; the option applies to generated ones");
  if (util && !a.mtype.empty())
    throw UsageError("--measurement-type applies to generated Gaussian ranges; " + a.data +
                     " is a UTIL UWB folder with recorded ranges");
  if (!util) {
    opt->stations = stationsOf(a, loadDeployment(a.bs_file), a.bs_file);
    ev->gt = data->groundtruth;
    return data_desc;
  }
  // A UTIL UWB flight: its IMU, ground truth (stamps minus the latency), anchors and recorded ranges, evaluated on
  // the airborne part against ground truth interpolated at the estimate's stamps.
  UtilUwbOptions uo;
  uo.range_sigma_m = a.sigma;
  uo.groundtruth_latency_s = a.gt_latency_s;
  const UtilUwbDataset u = loadUtilUwb(a.data, uo);
  for (const auto& w : u.warnings) std::cerr << "offline_run: warning: " << w << "\n";
  // init_mode auto (the shipped UWB settings): the whole recording from its first IMU sample, no ground truth at
  // run time; the ground truth, when the folder has it, only evaluates the airborne part. Otherwise (e.g. --set
  // init_mode=ground_truth) the run starts at the airborne part from the ground truth.
  const auto setting = [&](const std::string& k) {
    return a.settings.count(k) ? a.settings.at(k) : a.config_settings.count(k) ? a.config_settings.at(k) : "";
  };
  const bool self_init = setting("init_mode") == "auto";
  std::optional<std::pair<double, double>> span;
  if (!u.data.groundtruth.empty()) span = eval::airborneSpan(u.data.groundtruth, a.airborne_height_m);
  if (!self_init && !span)
    throw std::invalid_argument(a.data + (u.data.groundtruth.empty()
                                              ? std::string(": no gt_pose.csv, and init_mode is not auto")
                                              : ": the ground truth never rises " + std::to_string(a.airborne_height_m) +
                                                    " m above its floor level: no airborne part to run on"));
  if (self_init && !u.data.groundtruth.empty() && !span)
    std::cerr << "offline_run: warning: " << a.data << ": the ground truth never leaves the floor: no airborne "
              << "part to evaluate\n";
  if (self_init) {
    *data = u.data;
    data->groundtruth.clear();
    data->groundtruth_stamps_ns.clear();
  } else {
    *data = startAt(u.data, span->first);
  }
  opt->stations = a.bs_file_given ? stationsOf(a, loadDeployment(a.bs_file), a.bs_file)
                                  : stationsOf(a, u.anchors, u.anchors_path);
  if (!a.bs_file_given) a.bs_file = u.anchors_path;
  opt->recorded_ranges = u.twr.empty() ? u.tdoa : u.twr;
  opt->euroc_marker_roundtrip = false;
  if (span) ev->gt = eval::within(u.data.groundtruth, span->first, span->second);
  ev->ao.method = eval::Association::kInterpolate;
  ev->ao.max_dt_s = kMaxGtGapS;  // in-flight ground-truth gaps reach 43 ms
  Json skipped = Json::object();
  for (const auto& kv : u.skipped) skipped[kv.first] = kv.second;
  ev->extra["range_source"] = std::string("util_uwb/") + (u.twr.empty() ? "tdoa" : "twr");
  ev->extra["airborne_s"] = span ? Json::array({jsonNumber(span->first), jsonNumber(span->second)}) : Json(nullptr);
  if (u.data.heights_path.empty() && !a.quiet)
    std::cerr << "offline_run: " << a.data << " has no tof.csv: the run goes on without downward ranges\n";
  ev->extra["uwb"] = {{"measurements", u.twr.empty() ? "tdoa" : "twr"},
                      {"heights", u.data.heights.size()},
                      {"ranges", opt->recorded_ranges->size()},
                      {"range_bias_applied", !rangeBiasesOf(opt->stations).empty()},
                      {"groundtruth_latency_s", jsonNumber(a.gt_latency_s)},
                      {"rows_skipped", skipped}};
  return data_desc;
}

// --true-bs-file: the stations the ranges come from, by the ids of opt.stations (empty without the option).
std::map<int, StationConfig> trueStations(const OfflineToolArgs& a, const OfflineOptions& opt) {
  std::map<int, StationConfig> truth;
  if (a.true_bs_file.empty()) return truth;
  std::map<int, StationConfig> all;
  for (const auto& s : loadStations(a.true_bs_file)) all[s.bs.id] = s;
  for (const auto& s : opt.stations) {
    const auto it = all.find(s.bs.id);
    if (it == all.end())
      throw std::invalid_argument("--true-bs-file " + a.true_bs_file + ": no station with id " +
                                  std::to_string(s.bs.id) + " (a station of " + a.bs_file + ")");
    truth[s.bs.id] = it->second;
  }
  return truth;
}

// The --set and --config settings into opt's tables; returns the --set keys of the chosen baseline's own table
// (handed to makeStreamEstimator, which checks them).
std::map<std::string, std::string> applySettings(const OfflineToolArgs& a, OfflineOptions& opt) {
  std::map<std::string, std::string> baseline_settings;
  // A key may be the graph's (also the baselines' node grid, input checks and IMU noise), the input sequencer's, or
  // the chosen baseline's own.
  const ParamTable t = opt.estimator.table();
  const ParamTable seq_table = opt.sequencer.table();
  std::vector<std::string> own;
  if (a.estimator != "graph" && a.estimator != "gtsam") own = settingKeys(a.estimator);
  for (const auto& kv : a.settings) {
    const bool is_own = std::find(own.begin(), own.end(), kv.first) != own.end();
    try {
      if (t.has(kv.first)) t.set(kv.first, kv.second);
      else if (seq_table.has(kv.first)) seq_table.set(kv.first, kv.second);
      else if (!is_own) t.set(kv.first, kv.second);  // throws: lists the graph's keys
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--set: ") + e.what());
    }
    if (is_own) baseline_settings[kv.first] = kv.second;
  }
  // --config: the graph's keys (which also give every baseline its node grid, input checks and IMU noise) and the
  // input sequencer's.
  ParamTable both = opt.estimator.table();
  both.add(opt.sequencer.table());
  for (const auto& kv : a.config_settings) {
    try {
      both.set(kv.first, kv.second);
    } catch (const std::invalid_argument& e) {
      throw UsageError("--config " + a.config + ": " + e.what());
    }
  }
  return baseline_settings;
}

// The ranges of a run with generated ranges: Gaussian (of --measurement-type) or the signal layer's (--scenario),
// from the true stations when --true-bs-file gives them.
RangeSource rangeSourceOf(const OfflineToolArgs& a, const OfflineOptions& opt, const std::map<int, StationConfig>& truth) {
  RangeSource source = a.scenario.empty()
                           ? asMeasurementType(gaussianRangeSource(a.sigma, a.seed), mtypeOf(a), a.rx_clock_offset_m,
                                               a.rx_clock_drift_mps)
                           : toaRangeSource(a.source_dir + "/config/scenarios", a.scenario, a.mode, a.seed);
  if (truth.empty()) return source;
  std::vector<StationConfig> true_stations;
  for (const auto& s : opt.stations) true_stations.push_back(truth.at(s.bs.id));  // the order of --bs-file
  return [inner = source, true_stations](const Trajectory& gt, const std::vector<double>& epochs,
                                         const std::vector<StationConfig>&) { return inner(gt, epochs, true_stations); };
}

// The graph's run as a report: its record and its own estimates of the deployment (docs/measurement_models.md: range
// biases only with range_bias_model, station positions beside the deployment file's), the NLOS detection and the
// batch check.
Report graphReport(const OfflineResult& res, const OfflineOptions& opt, const std::map<int, StationConfig>& truth,
                   const EvalSetup& ev) {
  Report g;
  g.rec = graphRecord(res);
  RunRecord& r = g.rec;
  r.cpu_s = processCpuSeconds();
  r.max_rss_kb = processMaxRssKb();
  Json& x = g.extra;
  x["range_bias_estimates_m"] = Json::object();
  for (const auto& kv : res.range_bias_estimates_m) x["range_bias_estimates_m"][std::to_string(kv.first)] = jsonNumber(kv.second);
  x["bs_position_estimates"] = Json::object();
  double se_deployed = 0.0, se_estimated = 0.0;
  for (const auto& st : opt.stations) {
    const auto it = res.bs_position_estimates_m.find(st.bs.id);
    if (it == res.bs_position_estimates_m.end()) continue;
    Json& j = x["bs_position_estimates"][std::to_string(st.bs.id)];
    j = {{"position_m", jsonVec3(it->second)}, {"deployed_m", jsonVec3(st.bs.p_in_world)},
         {"shift_m", jsonNumber((it->second - st.bs.p_in_world).norm())}};
    if (truth.empty()) continue;
    const Vec3 p_true = truth.at(st.bs.id).bs.p_in_world;
    j["true_m"] = jsonVec3(p_true);
    j["error_m"] = jsonVec3(it->second - p_true);
    se_deployed += (st.bs.p_in_world - p_true).squaredNorm();
    se_estimated += (it->second - p_true).squaredNorm();
  }
  if (!truth.empty()) {
    const double n = double(opt.stations.size());
    x["bs_position_rms_error_m"] = {{"deployed", jsonNumber(std::sqrt(se_deployed / n))},
                                    {"estimated", jsonNumber(std::sqrt(se_estimated / n))}};
  }
  // NLOS detection against the signal layer's LOS truth (docs/measurement_models.md, "NLOS detection"): the flags at
  // the final estimate, and "online" at the update that added each range. Without truth (Gaussian ranges, recorded
  // data) the counts are 0 and precision / recall null.
  const auto nlosJson = [](const NlosDetection& d) {
    return Json{{"ranges_with_truth", d.ranges_with_truth}, {"true_positive", d.true_positive},
                {"false_positive", d.false_positive},       {"false_negative", d.false_negative},
                {"true_negative", d.true_negative},         {"precision", jsonNumber(d.precision())},
                {"recall", jsonNumber(d.recall())}};
  };
  x["nlos_detection"] = nlosJson(res.nlos_final);
  x["nlos_detection"]["online"] = nlosJson(res.nlos_online);
  if (res.batch_ran)
    x["batch_check"] = {{"status", res.batch_status},
                        {"pos_rms_diff_m", jsonNumber(res.batch_pos_rms_diff_m)},
                        {"rot_rms_diff_deg", jsonNumber(res.batch_rot_rms_diff_deg)},
                        {"ate_batch_m", jsonNumber(positionErrorsOrNan(res.batch, ev.gt, ev.ao).ate_rmse_m)}};
  return g;
}

// A baseline's run (stream estimator) as a report.
Report baselineReport(const std::string& name, const StreamRunResult& sr) {
  Report b;
  RunRecord& r = b.rec;
  r.estimator = name;
  r.smoothed = sr.trajectory;
  r.online = sr.online;
  r.update_ms = sr.update_ms;
  r.step_ms = sr.step_ms;
  r.rejected = sr.rejected;
  r.epochs_skipped_gt_gap = sr.epochs_skipped_gt_gap;
  r.diagnostics = sr.diagnostics;
  r.has_orientation = sr.has_orientation;
  r.num_nodes = sr.online.size();
  r.extra["errors"] = double(sr.errors);
  r.extra["failed"] = sr.failed ? 1.0 : 0.0;
  for (const auto& rm : sr.ranges) r.num_range_factors += rm.detected && std::isfinite(rm.range_m);
  r.cpu_s = processCpuSeconds();
  r.max_rss_kb = processMaxRssKb();
  return b;
}

}  // namespace

int runOfflineTool(OfflineToolArgs a) {
  fs::create_directories(a.out);
  {
    std::ofstream probe(a.out + "/.write_test");
    if (!probe) throw std::runtime_error("output directory " + a.out + " is not writable");
  }
  fs::remove(a.out + "/.write_test");
  Dataset data;
  OfflineOptions opt;
  EvalSetup ev;
  const std::string data_desc = loadFlight(a, &data, &opt, &ev);
  ev.faults_t0_s = startOf(data);
  a.num_bs = int(opt.stations.size());
  const std::map<int, StationConfig> truth = trueStations(a, opt);
  opt.duration_s = a.duration;
  opt.batch_check = a.batch_check;
  opt.record_problem = true;
  opt.estimator.smoother.relinearize_threshold = a.relin;
  opt.estimator.imu.integration_sigma = a.integration_sigma;
  // The settings through the parameter tables (the ROS node's keys), checked when the estimator is built.
  const auto baseline_settings = applySettings(a, opt);
  opt.faults = a.faults;
  auto warn = [](const std::string& m) { std::cerr << "warning: " << m << "\n"; };
  if (!a.quiet && a.gtsam_result.empty())
    std::cerr << "offline_run: " << data_desc << ", " << a.num_bs << " BSs, range sigma " << a.sigma << " m, seed "
              << a.seed << (a.faults.empty() ? std::string() : ", faults " + a.faults.str()) << "\n";
  const RangeSource source = rangeSourceOf(a, opt, truth);
  if (a.estimator != "graph" && a.estimator != "gtsam") {
    auto est = makeStreamEstimator(a.estimator, opt, baseline_settings, a.seed);
    est->setWarningHandler(warn);
    const auto sr = runOfflineWith(data, opt, source, *est);
    const Report b = baselineReport(a.estimator, sr);
    writeReport(a, data_desc, ev, faultsJson(a.faults, sr.faults, ev.faults_t0_s), b);
    printBaselineSummary(a, ev, b.rec);
    return evaluatedExitCode(ev, b.rec);
  }
  if (!a.gtsam_result.empty()) {
    Json faults;
    const Report g = gtsamReport(a, &faults);
    writeReport(a, data_desc, ev, faults, g);
    printBaselineSummary(a, ev, g.rec);
    return evaluatedExitCode(ev, g.rec);
  }
  const auto res = runOffline(data, opt, source, warn,
                              [&](const Estimator& est) { writeProblem(a.out + "/problem", est); });
  const Report g = graphReport(res, opt, truth, ev);
  writeReport(a, data_desc, ev, faultsJson(a.faults, res.faults, ev.faults_t0_s), g);
  const int graph_exit = evaluatedExitCode(ev, g.rec);
  // --estimator gtsam without its result: the graph's run that makes the problem (scripts/offline_run solves it).
  if (a.estimator != "gtsam") printGraphSummary(a, ev, res, g.rec);
  return graph_exit;
}

RunRecord graphRecord(const OfflineResult& res) {
  RunRecord r;
  r.estimator = "graph";
  r.smoothed = res.smoothed;
  r.online = res.online;
  r.odometry = res.odometry;
  r.update_ms = res.update_ms;
  r.step_ms = res.step_ms;
  r.rejected = res.rejected;
  r.epochs_skipped_gt_gap = res.epochs_skipped_gt_gap;
  r.num_nodes = res.num_nodes;
  r.num_range_factors = res.num_range_factors;
  r.update_groups.assign(res.update_groups.begin(), res.update_groups.end());
  r.update_relinearized.assign(res.update_relinearized.begin(), res.update_relinearized.end());
  r.refine_iterations = res.refine_iterations;
  r.refine_ms = res.refine_ms;
  r.updates_damped = res.damped_updates;
  r.updates_failed = res.failed_updates;
  r.integrity = res.integrity;
  r.reinitialisations = res.reinitialisations;
  r.suspect_stations = res.suspect_stations;
  r.excluded_stations = res.excluded_stations;
  r.diagnostics = res.diagnostics;
  r.extra["errors"] = double(res.errors);
  r.extra["failed"] = res.failed ? 1.0 : 0.0;
  return r;
}

namespace {
// A position error beyond this is a lost estimate, not an inaccurate one: larger than any room or hall the tools
// are meant for (the V1_01 room is 8 m across, the factory hall environment 40 m) [m].
constexpr double kDivergedErrorM = 1000.0;
}  // namespace

std::string noResultReason(const RunRecord& r, const Trajectory& gt, const eval::AssociationOptions& ao) {
  // A run in which the estimator failed is no success, even when a restart carried it to the end.
  const auto errors = r.extra.find("errors");
  if (errors != r.extra.end() && errors->second > 0) {
    const auto failed = r.extra.find("failed");
    const bool gave_up = failed != r.extra.end() && failed->second > 0;
    std::ostringstream os;
    os << r.estimator << " failed " << errors->second << " time(s) during the run ("
       << (gave_up ? "it gave up: the outputs end at the failure" : "restarted from the last good state")
       << "; metrics.json run.errors)";
    return os.str();
  }
  // An estimate the estimator itself does not trust is no result either: lost at the end, or never ok.
  if (!r.integrity.empty()) {
    const auto s = summarizeIntegrity(r.integrity, r.integrity.back().t_s);
    if (s.final_state == "lost") return r.estimator + ": the estimate was lost at the end of the run (integrity)";
    if (!s.ever_ok) return r.estimator + ": the estimate was never trusted (integrity never ok)";
  }
  if (gt.empty()) {
    // No ground truth: the estimate cannot be evaluated, only its own integrity (above) and its use of the data.
    if (!r.update_ms.empty() && r.num_range_factors > 0) return "";
    return r.estimator + " gave no estimate from the ranges";
  }
  const size_t n = eval::associateOrNone(r.smoothed, gt, ao).size();
  size_t unsupported = 0;
  const auto it = r.rejected.find("range_type_unsupported");
  if (it != r.rejected.end()) unsupported = it->second;
  // No update (a filter that refused every measurement: its trajectory is the initial state alone), a graph
  // without a single range factor (IMU dead reckoning), or a baseline that refused every range it was given as of a
  // type it does not model (the PF on TDOA: its updates are IMU propagation alone; a baseline's num_range_factors
  // counts the ranges given to it) is not an estimate from the data either.
  // (A baseline that refused most of the ranges it was given as unsupported ran on the IMU: the ranges before a
  // self-initialised start are given but never reach it, so "all refused" is "at least half refused".)
  const bool used_data = !r.update_ms.empty() && (r.estimator != "graph" || r.num_range_factors > 0) &&
                         (r.estimator == "graph" || r.num_range_factors == 0 || 2 * unsupported < r.num_range_factors);
  if (n > 0 && used_data) {
    // A diverged estimate (e.g. the ESKF counting eskf_diverged) is written, but it is no result either.
    const auto e = positionErrorsOrNan(r.smoothed, gt, ao);
    if (std::isfinite(e.ate_rmse_m) && e.max_m < kDivergedErrorM) return "";
    std::ostringstream os;
    os << r.estimator << " diverged: its largest position error is " << e.max_m << " m (the limit for a result is "
       << kDivergedErrorM << " m)";
    return os.str();
  }
  std::string why = r.estimator + " gave no estimate to evaluate";
  if (unsupported > 0)
    why += " (" + std::to_string(unsupported) + " measurements of a type it does not model were refused)";
  return why;
}

}  // namespace pipeline
}  // namespace til
