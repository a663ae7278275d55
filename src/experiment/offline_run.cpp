#include "toa_imu_localization/experiment/offline_run.h"

#include <Eigen/QR>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <random>
#include <stdexcept>

#include "toa_imu_localization/backend/batch_solver.h"
#include "toa_imu_localization/io/json_io.h"
#include "toa_imu_localization/common/so3.h"
#include "toa_imu_localization/input/ground_truth_buffer.h"
#include "toa_imu_localization/estimation/imu_odometry.h"
#include "toa_imu_localization/radio/toa_generator.h"
#include "toa_imu_localization/estimation/stream_estimators.h"

namespace til {
namespace pipeline {

namespace fs = std::filesystem;

bool interpolatePosition(const Trajectory& gt, double t, Vec3* p, double max_gap_s) {
  if (gt.empty() || t < gt.front().t_s || t > gt.back().t_s) return false;
  auto it = std::lower_bound(gt.begin(), gt.end(), t, [](const StampedPose& s, double tt) { return s.t_s < tt; });
  if (it == gt.begin()) {
    *p = it->p_body_in_world;
    return true;
  }
  const StampedPose& b = *it;
  const StampedPose& a = *(it - 1);
  if (b.t_s - a.t_s > max_gap_s) return false;
  const double w = (t - a.t_s) / (b.t_s - a.t_s);
  *p = (1.0 - w) * a.p_body_in_world + w * b.p_body_in_world;
  return true;
}

RangeSource gaussianRangeSource(double sigma_m, std::uint64_t seed) {
  if (!(sigma_m > 0.0)) throw std::invalid_argument("range sigma must be positive");
  return [sigma_m, seed](const Trajectory& gt, const std::vector<double>& epochs,
                         const std::vector<StationConfig>& stations) {
    const std::vector<BaseStation> bss = positionsOf(stations);
    std::vector<std::mt19937_64> rng;
    for (const auto& bs : bss) rng.emplace_back(seed * 1000003ULL + std::uint64_t(bs.id));
    std::normal_distribution<double> N01(0.0, 1.0);
    std::vector<RangeMeasurement> out;
    for (double t : epochs) {
      Vec3 p;
      if (!interpolatePosition(gt, t, &p)) continue;
      for (size_t k = 0; k < bss.size(); ++k) {
        RangeMeasurement r;
        r.t_s = t;
        r.bs_id = bss[k].id;
        r.true_range_m = (p - bss[k].p_in_world).norm();
        r.range_m = r.true_range_m + sigma_m * N01(rng[k]);
        r.sigma_m = sigma_m;
        out.push_back(r);
      }
    }
    return out;
  };
}

RangeSource toaRangeSource(const std::string& scenario_dir, const std::string& scenario, const std::string& mode,
                           std::uint64_t seed) {
  // Load and validate now, so that a bad scenario or mode fails before any run starts.
  radio::ToaGeneratorConfig base;
  base.scenario = radio::loadScenario(scenario_dir, scenario);
  base.mode = radio::parseDetectionMode(mode);
  base.seed = seed;
  return [base](const Trajectory& gt, const std::vector<double>& epochs, const std::vector<StationConfig>& bss) {
    radio::ToaGeneratorConfig cfg = base;
    cfg.base_stations = bss;
    if (!epochs.empty() && epochs.size() > 1) cfg.epoch_rate_hz = 1.0 / (epochs[1] - epochs[0]);
    radio::ToaGenerator gen(cfg);
    std::vector<RangeMeasurement> out;
    const double t_last = epochs.empty() ? -1e300 : epochs.back() + 1e-6;
    for (auto& r : gen.generateSeries(gt))
      if (r.t_s <= t_last) out.push_back(r);
    return out;
  };
}

namespace {

// Ranges grouped by epoch stamp (one TOA array per epoch, as the generator node publishes them).
std::vector<std::pair<double, std::vector<RangeMeasurement>>> byEpoch(std::vector<RangeMeasurement> ranges) {
  std::stable_sort(ranges.begin(), ranges.end(),
                   [](const RangeMeasurement& a, const RangeMeasurement& b) { return a.t_s < b.t_s; });
  std::vector<std::pair<double, std::vector<RangeMeasurement>>> out;
  for (const auto& r : ranges) {
    if (out.empty() || out.back().first != r.t_s) out.push_back({r.t_s, {}});
    out.back().second.push_back(r);
  }
  return out;
}

}  // namespace

double startOf(const Dataset& data) {
  if (!data.groundtruth.empty()) return data.groundtruth.front().t_s;
  if (!data.imu.empty()) return data.imu.front().t_s;
  throw std::invalid_argument("the dataset has neither ground truth nor IMU samples");
}

Dataset cutFlight(const Dataset& data, double duration_s, bool need_groundtruth) {
  if (need_groundtruth && data.groundtruth.size() < 3) throw std::invalid_argument("the dataset has no usable ground truth");
  if (data.imu.size() < 2) throw std::invalid_argument("the dataset has no usable IMU stream");
  if (!(duration_s > 0.0)) return data;
  const double t_stop = startOf(data) + duration_s;
  Dataset d = data;
  auto cut = [&](auto& v, auto& ns) {
    size_t n = 0;
    while (n < v.size() && v[n].t_s <= t_stop) ++n;
    v.resize(n);
    if (ns.size() > n) ns.resize(n);
  };
  cut(d.imu, d.imu_stamps_ns);
  cut(d.groundtruth, d.groundtruth_stamps_ns);
  std::vector<int64_t> no_stamps;
  cut(d.heights, no_stamps);
  return d;
}

Dataset asPlayedFromBag(const Dataset& data) {
  const auto T_BS = poseFromRowMajor4x4(eurocViconTBS());
  Dataset d = data;
  for (auto& g : d.groundtruth) g = viaViconMarker(g, *T_BS);
  return d;
}

std::vector<RangeMeasurement> rangesFor(const Dataset& flight, const OfflineOptions& opt, const RangeSource& source,
                                        const std::vector<StationConfig>& stations, size_t* skipped_gt_gap) {
  // The generator node's epochs (ros_layer::ToaGeneratorRos): t_first + k / rate with t_first the first
  // ground-truth stamp and rate = 1 / ((t_first + 1 / rate_hz) - t_first), the double toaRangeSource hands the signal
  // layer, each published once a pose after it exists.
  const Trajectory& gt = flight.groundtruth;
  const double t_first = gt.front().t_s;
  const double rate = 1.0 / ((t_first + 1.0 / opt.range_rate_hz) - t_first);
  std::vector<double> epochs;
  for (long k = 0;; ++k) {
    const double t = t_first + double(k) / rate;
    if (!(gt.back().t_s > t)) break;
    epochs.push_back(t);
  }
  std::vector<RangeMeasurement> all = source(gt, epochs, stations);
  // The sources interpolate the ground truth (the signal layer across any hole): drop every epoch inside a
  // ground-truth gap here, for every source, as the generator node does with max_gt_gap_s.
  std::vector<double> gap_epochs;
  for (double t : epochs) {
    auto b = std::lower_bound(gt.begin(), gt.end(), t, [](const StampedPose& s, double tt) { return s.t_s < tt; });
    if (b == gt.begin() || b == gt.end() || b->t_s == t) continue;
    if (b->t_s - (b - 1)->t_s > opt.max_gt_gap_s) gap_epochs.push_back(t);
  }
  if (skipped_gt_gap) *skipped_gt_gap = gap_epochs.size();
  if (gap_epochs.empty()) return all;
  std::vector<RangeMeasurement> out;
  for (const auto& r : all)
    if (!std::binary_search(gap_epochs.begin(), gap_epochs.end(), r.t_s)) out.push_back(r);
  return out;
}

EstimatorSpec estimatorSpecOf(const OfflineOptions& opt) {
  EstimatorSpec s;
  s.stations = opt.stations;
  s.graph = opt.estimator;
  s.refine_iterations = opt.refine_iterations;
  return s;
}

SequencerParams sequencerParamsFor(const OfflineOptions& opt) {
  SequencerParams sp = opt.sequencer;
  sp.range_bias_m = rangeBiasesOf(opt.stations);
  return sp;
}

Dataset startAt(const Dataset& data, double t_s) {
  Dataset d = data;
  auto cut = [&](auto& v, auto& ns) {
    size_t n = 0;
    while (n < v.size() && v[n].t_s < t_s) ++n;
    v.erase(v.begin(), v.begin() + long(n));
    ns.erase(ns.begin(), ns.begin() + long(std::min(n, ns.size())));  // empty, or one stamp per sample
  };
  cut(d.imu, d.imu_stamps_ns);
  cut(d.groundtruth, d.groundtruth_stamps_ns);
  std::vector<int64_t> no_stamps;
  cut(d.heights, no_stamps);
  return d;
}

PreparedFlight prepareFlight(const Dataset& data, const OfflineOptions& opt, const RangeSource& source) {
  // Recorded ranges need no ground truth (a flight without it starts at its first IMU sample); generated ones
  // are made from it.
  const bool need_gt = !opt.recorded_ranges;
  if (need_gt && data.groundtruth.empty()) throw std::invalid_argument("the dataset has no usable ground truth");
  const double t0 = startOf(data);
  PreparedFlight p;
  auto played = [&](const Dataset& d) { return opt.euroc_marker_roundtrip ? asPlayedFromBag(d) : d; };
  if (opt.faults.empty()) {
    p.flight = played(cutFlight(data, opt.duration_s, need_gt));
  } else {
    Dataset faulty = data;
    p.faults = applyToDataset(opt.faults, t0, &faulty);
    p.flight = played(cutFlight(faulty, opt.duration_s, need_gt));
  }
  if (opt.recorded_ranges) {
    const bool gt = !p.flight.groundtruth.empty();
    const double a = gt ? p.flight.groundtruth.front().t_s : p.flight.imu.front().t_s;
    const double b = gt ? p.flight.groundtruth.back().t_s : p.flight.imu.back().t_s;
    for (const auto& r : *opt.recorded_ranges)
      if (r.t_s >= a && r.t_s <= b) p.ranges.push_back(r);
  } else {
    p.ranges = rangesFor(p.flight, opt, source, opt.stations, &p.epochs_skipped_gt_gap);
  }
  if (!opt.faults.empty()) applyToRanges(opt.faults, t0, &p.ranges, &p.faults);
  return p;
}

void feedAsBag(const Dataset& flight, const std::vector<RangeMeasurement>& ranges, InputSequencer& seq,
               const std::function<void(const ImuSample&)>& before_imu) {
  const auto toa = byEpoch(ranges);
  size_t i = 0, j = 0, k = 0, h = 0;
  const auto& imu = flight.imu;
  const auto& gt = flight.groundtruth;
  const auto& hs = flight.heights;  // other onboard sensors: at their own stamps, before the IMU sample after them
  auto heightsUpTo = [&](double t) {
    for (; h < hs.size() && hs[h].t_s <= t; ++h) seq.addHeight(hs[h]);
  };
  if (gt.empty()) {
    // No ground truth (a real flight as recorded): every message at its own stamp, ranges before the IMU sample
    // of the same stamp.
    for (; i < imu.size(); ++i) {
      while (k < toa.size() && toa[k].first <= imu[i].t_s) {
        seq.addRanges(toa[k].first, toa[k].second);
        ++k;
      }
      heightsUpTo(imu[i].t_s);
      if (before_imu) before_imu(imu[i]);
      seq.addImu(imu[i]);
    }
    for (; k < toa.size(); ++k) seq.addRanges(toa[k].first, toa[k].second);
    seq.finish();
    return;
  }
  while (i < imu.size() || j < gt.size()) {
    if (j >= gt.size() || (i < imu.size() && imu[i].t_s <= gt[j].t_s)) {
      heightsUpTo(imu[i].t_s);
      if (before_imu) before_imu(imu[i]);
      seq.addImu(imu[i++]);
      continue;
    }
    const double t = gt[j].t_s;
    seq.addGroundTruth(gt[j++]);
    // The generator publishes an epoch once a pose after it has arrived.
    while (k < toa.size() && toa[k].first < t) {
      seq.addRanges(toa[k].first, toa[k].second);
      ++k;
    }
  }
  seq.finish();
}

namespace {

StampedPose toStamped(const NavState& s) { return pipeline::toStamped(s.t_s, s.pose); }

}  // namespace

OfflineResult runOffline(const Dataset& data, const OfflineOptions& opt, const RangeSource& source,
                         const std::function<void(const std::string&)>& warn,
                         const std::function<void(const Estimator&)>& after) {
  if (opt.stations.empty())
    throw std::invalid_argument("no base stations given (OfflineOptions::stations; load a deployment file with loadStations)");
  OfflineResult res;
  const EstimatorSettings settings = settingsFor(estimatorSpecOf(opt));  // the stations wired in
  if (settings.graph.smoother_window_s > 0.0) {
    if (!settings.graph.keep_history)
      throw std::invalid_argument("keep_history false keeps no record of the run, and an offline run's outputs are "
                                  "that record (scripts/bench_scaling --bounded runs without it)");
    if (opt.batch_check)
      throw std::invalid_argument("--batch-check compares the whole graph with a batch solution: not in the bounded "
                                  "mode (smoother_window_s > 0), which has marginalised the old nodes");
  }
  PreparedFlight prep = prepareFlight(data, opt, source);
  const Dataset& flight = prep.flight;
  res.ranges = std::move(prep.ranges);
  res.faults = prep.faults;
  res.epochs_skipped_gt_gap = prep.epochs_skipped_gt_gap;
  auto make = [&] {
    std::shared_ptr<GraphStreamEstimator> g(
        static_cast<GraphStreamEstimator*>(makeEstimator("graph", settings).release()));
    g->estimator().recordIntervals(opt.record_problem);
    return g;
  };
  InputSequencer* seqp = nullptr;
  // The graph that gives the outputs: the one estimator, or a heading search's current best.
  auto graph = [&]() -> GraphStreamEstimator& {
    return dynamic_cast<GraphStreamEstimator&>(seqp->estimator().active());
  };
  // IMU-rate odometry as the ROS node computes it: each sample propagated from the newest anchor available when
  // it arrives (an update is offered for the next sample; AsyncSequencer with threaded = false does the same).
  ImuOdometry odo(ImuOdometryParams::from(settings.graph));
  std::optional<OdometryAnchor> anchor;
  SequencerEvents ev;
  ev.warn = warn;
  ev.initialized = [&](const NavState& x0) {
    res.initial = x0;
    anchor = anchorOf(graph(), x0);
  };
  ev.update = [&](const StreamUpdate& su, const Epoch&) {
    anchor = anchorOf(graph(), su.state);
    const NodeUpdate& u = graph().lastNodeUpdate();
    res.update_status.push_back(backend::toString(u.result.status));
    res.update_groups.push_back(u.result.reeliminated_groups);
    res.update_relinearized.push_back(u.result.relinearized_variables);
    res.update_backsubstituted.push_back(u.result.backsubstituted_groups);
    res.damped_updates += u.result.status == backend::UpdateStatus::kDamped;
    res.failed_updates += u.result.status == backend::UpdateStatus::kFailed;
  };
  // Self-initialised runs build estimators as they need them (heading hypotheses, re-initialisation after a
  // loss); the others start with one. Either way a failed update restarts a fresh graph from the last good state
  // (at most max_recoveries times), as in the ROS node: the same input gives the same run.
  const SequencerParams sp = sequencerParamsFor(opt);
  InputSequencer seq = sp.init.mode == "auto" ? InputSequencer(sp, make, ev) : InputSequencer(sp, make(), make, ev);
  seqp = &seq;
  // The final MAP estimate: Gauss-Newton refinement of the whole graph with the smoother's own factorisation
  // (the per-update relinearisation and wildfire thresholds trade exactness for speed while running), in finish().
  feedAsBag(flight, res.ranges, seq, [&](const ImuSample& s) {
    if (anchor) odo.offer(*anchor), anchor.reset();
    if (const auto o = odo.addImu(s)) res.odometry.push_back(toStamped(o->state));
  });
  if (!seq.initialized() && seq.trajectory().empty())
    throw std::invalid_argument(sp.init.mode == "auto"
                                    ? "init_mode auto never initialised: no window of " +
                                          std::to_string(sp.init.static_window_s) +
                                          " s with the vehicle still and ranges that fix its position"
                                    : "the IMU stream never reaches the ground truth's start");
  // A failure is counted and the run's outputs kept (up to the failure where the estimator gave up).
  res.errors = seq.errors();
  res.failed = seq.failed();
  res.last_error = seq.lastError();
  const Estimator& est = graph().estimator();
  const auto diag = seq.estimator().diagnostics();
  res.refine_iterations = int(diag.at("refine_iterations"));
  res.refine_ms = diag.at("refine_ms");
  res.smoothed_states = est.smoothed();
  // The whole run: the trajectories of estimators before a re-initialisation, then the current one's.
  for (const auto& st : seq.trajectory()) res.smoothed.push_back(toStamped(st));
  res.integrity = seq.integrity();
  res.reinitialisations = seq.reinitialisations();
  res.suspect_stations = seq.suspectStations();
  res.excluded_stations = seq.excludedStations();
  res.diagnostics = diag;
  res.rejected = seq.rejected();
  res.online = seq.online();
  res.update_ms = seq.updateMs();
  res.step_ms = seq.stepMs();
  res.num_nodes = est.numNodes();
  res.num_range_factors = est.rangesAttached();
  res.range_bias_estimates_m = est.rangeBiasEstimates();
  res.bs_position_estimates_m = est.bsPositionEstimates();
  {
    const auto verdicts = est.rangeVerdicts();
    res.nlos_final = nlosDetection(verdicts, true);
    res.nlos_online = nlosDetection(verdicts, false);
  }

  if (opt.batch_check) {
    const auto& sm = est.smoother();
    backend::Values v = sm.estimate();
    const auto br = backend::optimizeBatch(sm.factors(), v);
    res.batch_ran = true;
    res.batch_status = br.status;
    double dp = 0, dr = 0;
    for (size_t i = 0; i < res.num_nodes; ++i) {
      const Pose3 a = v.pose(backend::X(i));
      const auto& b = res.smoothed_states[i].pose;
      dp += (a.p_body_in_world - b.p_body_in_world).squaredNorm();
      const double ang = so3::Log(a.R_world_body.transpose() * b.R_world_body).norm() * 180.0 / M_PI;
      dr += ang * ang;
      NavState s = res.smoothed_states[i];
      s.pose = a;
      res.batch.push_back(toStamped(s));
    }
    res.batch_pos_rms_diff_m = std::sqrt(dp / res.num_nodes);
    res.batch_rot_rms_diff_deg = std::sqrt(dr / res.num_nodes);
  }
  if (after && est.initialized()) after(est);
  return res;
}

StreamRunResult runOfflineWith(const Dataset& data, const OfflineOptions& opt, const RangeSource& source,
                               StreamEstimator& est,
                               const std::function<void(const StreamUpdate&, const Epoch&)>& on_update) {
  if (est.initialized()) throw std::invalid_argument("runOfflineWith needs an estimator that is not initialised");
  if (opt.stations.empty())
    throw std::invalid_argument("no base stations given (OfflineOptions::stations; load a deployment file with loadStations)");
  StreamRunResult res;
  PreparedFlight prep = prepareFlight(data, opt, source);
  const Dataset& flight = prep.flight;
  res.ranges = std::move(prep.ranges);
  res.faults = prep.faults;
  res.epochs_skipped_gt_gap = prep.epochs_skipped_gt_gap;
  SequencerEvents ev;
  ev.initialized = [&](const NavState& x0) { res.initial = x0; };
  ev.update = [&](const StreamUpdate& u, const Epoch& e) {
    res.update_status.push_back(u.status);
    if (on_update) on_update(u, e);
  };
  // Not owned: the caller keeps est (and reads it afterwards); without a factory a failure ends the run.
  InputSequencer seq(sequencerParamsFor(opt), std::shared_ptr<StreamEstimator>(&est, [](StreamEstimator*) {}), {}, ev);
  feedAsBag(flight, res.ranges, seq);
  if (!seq.initialized()) throw std::invalid_argument("the IMU stream never reaches the ground truth's start");
  res.diagnostics = est.diagnostics();
  res.finish_ms = res.diagnostics.count("refine_ms") ? res.diagnostics.at("refine_ms") : 0.0;
  for (const auto& s : seq.trajectory()) res.trajectory.push_back(toStamped(s));
  res.rejected = seq.rejected();
  res.online = seq.online();
  res.update_ms = seq.updateMs();
  res.step_ms = seq.stepMs();
  res.has_orientation = est.hasOrientation();
  res.errors = seq.errors();
  res.failed = seq.failed();
  return res;
}

}  // namespace pipeline
}  // namespace til
