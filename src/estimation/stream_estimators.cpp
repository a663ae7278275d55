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
  refined_ = est_.refine(refine_iterations_);
  refine_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

std::map<std::string, double> GraphStreamEstimator::diagnostics() const {
  return {{"nodes", double(est_.numNodes())}, {"range_factors", double(est_.rangesAttached())},
          {"updates_damped", double(damped_)}, {"updates_failed", double(failed_)},
          {"refine_iterations", double(refined_)}, {"refine_ms", refine_ms_},
          {"ranges_gated", double(est_.rangesGated())}, {"gate_reopened", double(est_.gateReopened())},
          {"imu_noise_scale_final", est_.imuNoiseScale()}, {"imu_noise_scale_max", est_.imuNoiseScaleMax()},
          {"imu_noise_scale_mean", est_.imuNoiseScaleMean()}, {"heights_used", double(est_.heightsUsed())},
          {"floor_height_m", est_.floorEstimate()}, {"late_too_old", double(est_.lateTooOld())}};
}

const std::vector<std::string>& streamEstimatorNames() {
  static const std::vector<std::string> n = {"graph", "pf", "eskf", "multilateration"};
  return n;
}

void EstimatorSettings::setStations(const std::vector<StationConfig>& stations) {
  graph.setStations(stations);
  pf.input.base_stations = eskf.input.base_stations = mlat.input.base_stations = positionsOf(stations);
}

void EstimatorSettings::shareGraphInput() {
  baseline::EpochInputParams in;
  in.imu = graph.imu;
  in.epoch_rate_hz = graph.node_rate_hz;
  in.range_time_tolerance_s = graph.range_time_tolerance_s;
  in.range_sigma_floor_m = graph.range_sigma_floor_m;
  in.max_range_m = graph.max_range_m;
  in.max_imu_gap_s = graph.max_imu_gap_s;
  in.base_stations = pf.input.base_stations;
  pf.input = eskf.input = mlat.input = in;
  eskf.lever_arm_body_m = graph.lever_arm_body_m;
}

ParamTable EstimatorSettings::table(const std::string& name) {
  if (name == "graph") return graph.table();
  if (name == "pf") return pf.table();
  if (name == "eskf") return eskf.table();
  if (name == "multilateration") return mlat.table();
  throw std::invalid_argument("unknown estimator '" + name + "' (graph, pf, eskf, multilateration; gtsam runs "
                              "through scripts/offline_run)");
}

std::vector<std::string> EstimatorSettings::validate(const std::string& name) const {
  if (name == "graph") return graph.validate();
  if (name == "pf") return pf.validate();
  if (name == "eskf") return eskf.validate();
  if (name == "multilateration") return mlat.validate();
  return {"unknown estimator '" + name + "'"};
}

EstimatorSettings settingsFor(const EstimatorSpec& spec, std::uint64_t seed) {
  EstimatorSettings s;
  s.graph = spec.graph;
  s.refine_iterations = spec.refine_iterations;
  s.setStations(spec.stations);
  s.shareGraphInput();
  s.pf.seed = seed;
  return s;
}

std::unique_ptr<StreamEstimator> makeEstimator(const std::string& name, const EstimatorSettings& s) {
  if (name == "graph") return std::make_unique<GraphStreamEstimator>(s.graph, s.refine_iterations);
  if (name == "pf") return std::make_unique<baseline::ParticleFilter>(s.pf);
  if (name == "eskf") return std::make_unique<baseline::Eskf>(s.eskf);
  if (name == "multilateration") return std::make_unique<baseline::MultilaterationEstimator>(s.mlat);
  throw std::invalid_argument("unknown estimator '" + name + "' (graph, pf, eskf, multilateration)");
}

namespace {
// The named estimator's keys in s, with the graph's final refinement for the graph.
ParamTable settingsTable(const std::string& name, EstimatorSettings* s) {
  ParamTable t = s->table(name);
  if (name == "graph") t.add("refine_iterations", &s->refine_iterations);
  return t;
}
}  // namespace

std::vector<std::string> settingKeys(const std::string& name) {
  EstimatorSettings s;
  std::vector<std::string> out;
  const ParamTable t = settingsTable(name, &s);
  for (const auto& kv : t.fields()) out.push_back(kv.first);
  return out;
}

std::unique_ptr<StreamEstimator> makeStreamEstimator(const std::string& name, const EstimatorSpec& spec,
                                                     const std::map<std::string, std::string>& settings,
                                                     std::uint64_t seed) {
  EstimatorSettings s = settingsFor(spec, seed);
  const ParamTable t = settingsTable(name, &s);
  for (const auto& kv : settings) {
    try {
      t.set(kv.first, kv.second);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("estimator " + name + ": " + e.what());
    }
  }
  return makeEstimator(name, s);
}

}  // namespace pipeline
}  // namespace til
