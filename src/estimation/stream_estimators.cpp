#include "toa_imu_localization/estimation/stream_estimators.h"

#include <chrono>
#include <cmath>
#include <stdexcept>

namespace til {
namespace pipeline {

GraphStreamEstimator::GraphStreamEstimator(const EstimatorParams& p, int refine_iterations)
    : est_(p), refine_iterations_(refine_iterations) {}

std::optional<StreamUpdate> GraphStreamEstimator::step(const Epoch& e) {
  last_ = est_.addEpoch(e);
  StreamUpdate su;
  su.epoch = e.index;
  su.t_s = last_.t_s;
  su.state = last_.newest;
  su.time_ms = last_.time_ms;
  su.num_ranges = last_.num_ranges;
  su.innovations = last_.innovations;
  su.status = backend::toString(last_.result.status);
  damped_ += last_.result.status == backend::UpdateStatus::kDamped;
  failed_ += last_.result.status == backend::UpdateStatus::kFailed;
  return su;
}

void GraphStreamEstimator::finish() {
  if (!est_.initialized()) return;
  const auto t = std::chrono::steady_clock::now();
  refined_ = est_.smoother().refine(refine_iterations_);
  refine_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

std::map<std::string, double> GraphStreamEstimator::diagnostics() const {
  return {{"nodes", double(est_.numNodes())}, {"range_factors", double(est_.attachedRanges().size())},
          {"updates_damped", double(damped_)}, {"updates_failed", double(failed_)},
          {"refine_iterations", double(refined_)}, {"refine_ms", refine_ms_},
          {"ranges_gated", double(est_.rangesGated())}, {"gate_reopened", double(est_.gateReopened())},
          {"imu_noise_scale_final", est_.imuNoiseScale()}, {"imu_noise_scale_max", est_.imuNoiseScaleMax()},
          {"imu_noise_scale_mean", est_.imuNoiseScaleMean()}, {"heights_used", double(est_.heightsUsed())},
          {"floor_height_m", est_.floorEstimate()}};
}

const std::vector<std::string>& streamEstimatorNames() {
  static const std::vector<std::string> n = {"graph", "pf", "eskf", "multilateration"};
  return n;
}

namespace {

baseline::EpochInputParams inputFor(const EstimatorSpec& opt) {
  baseline::EpochInputParams in;
  in.imu = opt.graph.imu;
  in.epoch_rate_hz = opt.graph.node_rate_hz;
  in.range_time_tolerance_s = opt.graph.range_time_tolerance_s;
  in.range_sigma_floor_m = opt.graph.range_sigma_floor_m;
  in.max_range_m = opt.graph.max_range_m;
  in.max_imu_gap_s = opt.graph.max_imu_gap_s;
  in.base_stations = positionsOf(opt.stations);
  return in;
}

// The parameters of an estimator by name, with its table (the ROS nodes read the same tables).
struct Configured {
  EstimatorParams graph;
  int refine = 10;
  baseline::PfParams pf;
  baseline::EskfParams eskf;
  baseline::MultilaterationParams mlat;
  ParamTable table;
  Configured(const std::string& name, const EstimatorSpec& opt, std::uint64_t seed) {
    graph = opt.graph;
    graph.setStations(opt.stations);
    refine = opt.refine_iterations;
    pf.input = eskf.input = mlat.input = inputFor(opt);
    pf.seed = seed;
    eskf.lever_arm_body_m = opt.graph.lever_arm_body_m;
    if (name == "graph") table = graph.table().add("refine_iterations", &refine);
    else if (name == "pf") table = pf.table();
    else if (name == "eskf") table = eskf.table();
    else if (name == "multilateration") table = mlat.table();
    else
      throw std::invalid_argument("unknown estimator '" + name + "' (graph, pf, eskf, multilateration; gtsam runs "
                                  "through scripts/offline_run)");
  }
  Configured(const Configured&) = delete;  // the table points into this object
};

}  // namespace

std::vector<std::string> settingKeys(const std::string& name) {
  const Configured c(name, EstimatorSpec{}, 1);
  std::vector<std::string> out;
  for (const auto& kv : c.table.fields()) out.push_back(kv.first);
  return out;
}

std::unique_ptr<StreamEstimator> makeStreamEstimator(const std::string& name, const EstimatorSpec& spec,
                                                     const std::map<std::string, std::string>& settings,
                                                     std::uint64_t seed) {
  Configured c(name, spec, seed);
  for (const auto& kv : settings) {
    try {
      c.table.set(kv.first, kv.second);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("estimator " + name + ": " + e.what());
    }
  }
  // Checked as the ROS nodes check them (the constructors throw with every problem listed).
  if (name == "graph") return std::make_unique<GraphStreamEstimator>(c.graph, c.refine);
  if (name == "pf") return std::make_unique<baseline::ParticleFilter>(c.pf);
  if (name == "eskf") return std::make_unique<baseline::Eskf>(c.eskf);
  return std::make_unique<baseline::MultilaterationEstimator>(c.mlat);
}

}  // namespace pipeline
}  // namespace til
