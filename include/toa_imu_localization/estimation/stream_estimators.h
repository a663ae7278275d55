/// @file stream_estimators.h
/// @brief Every estimator behind StreamEstimator, built by name from one specification (the factory the offline
///        runner, the experiments and the tests use).
#pragma once

#include <map>
#include <memory>
#include <string>

#include "toa_imu_localization/estimation/eskf.h"
#include "toa_imu_localization/estimation/multilateration.h"
#include "toa_imu_localization/estimation/particle_filter.h"
#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/estimation/estimator.h"
#include "toa_imu_localization/estimation/stream_estimator.h"

namespace til {
namespace pipeline {

/// The factor-graph Estimator behind the StreamEstimator interface (updates = graph nodes; trajectory = smoothed,
/// after finish()'s Gauss-Newton refinement).
class GraphStreamEstimator : public StreamEstimator {
 public:
  GraphStreamEstimator(const EstimatorParams& p, int refine_iterations = 10);
  std::string name() const override { return "graph"; }
  EpochGridParams gridParams() const override { return est_.params().grid(); }
  void initialize(const NavState& x0) override { est_.initialize(x0); }
  void initializeWith(const NavState& x0, const InitialSigmas& s) override { est_.initialize(x0, s); }
  void setSearching(bool searching) override { est_.setSearching(searching); }
  bool initialized() const override { return est_.initialized(); }
  std::optional<StreamUpdate> step(const Epoch& e) override;
  void finish() override;
  std::vector<NavState> trajectory() const override { return est_.smoothed(); }
  std::optional<NavState> propagated(const std::vector<ImuPiece>& since) const override { return est_.propagated(since); }
  MatX poseCovariance() const override { return est_.newestPoseCovariance(); }
  MatX poseVelocityCovariance() const override { return est_.newestPoseVelocityCovariance(); }
  std::map<std::string, double> diagnostics() const override;
  bool keepsHistory() const override {
    return est_.params().keep_history || !est_.bounded();
  }
  Estimator& estimator() { return est_; }
  const Estimator& estimator() const { return est_; }
  /// The graph update of the last step().
  const NodeUpdate& lastNodeUpdate() const { return last_; }

 private:
  Estimator est_;
  int refine_iterations_;
  int refined_ = 0;
  double refine_ms_ = 0.0;
  size_t damped_ = 0, failed_ = 0;
  NodeUpdate last_;
};

/// Names accepted by makeEstimator and makeStreamEstimator.
const std::vector<std::string>& streamEstimatorNames();

/// What every estimator is built from: the deployment's stations, the graph's parameters (whose IMU densities,
/// node rate and input limits the filters share) and the graph's final Gauss-Newton refinement.
struct EstimatorSpec {
  std::vector<StationConfig> stations;
  EstimatorParams graph;  ///< base_stations is overwritten from stations
  int refine_iterations = 10;
};

/// The parameters of every estimator, wired to one deployment: what makeEstimator builds from. The offline runs,
/// the experiments and the ROS nodes read their keys through table() and construct through makeEstimator.
struct EstimatorSettings {
  EstimatorParams graph;
  int refine_iterations = 10;  ///< the graph's final refinement (offline key refine_iterations)
  baseline::PfParams pf;
  baseline::EskfParams eskf;
  baseline::MultilaterationParams mlat;
  /// Every estimator gets the stations: the graph their positions and per-station position priors (setStations),
  /// the filters their positions.
  void setStations(const std::vector<StationConfig>& stations);
  /// The filters' input (IMU densities, node grid, input checks) and the ESKF's lever arm taken from the graph's
  /// parameters, so that one key means one thing for every estimator.
  void shareGraphInput();
  /// The named estimator's own keys (graph | pf | eskf | multilateration; the filters' include their input's).
  /// The table points into this object. Throws std::invalid_argument on another name.
  ParamTable table(const std::string& name);
  /// Every problem of the named estimator's parameters (empty: it can be built).
  std::vector<std::string> validate(const std::string& name) const;
};

/// The settings of spec: its stations and graph parameters shared with every filter, the PF seeded with seed.
EstimatorSettings settingsFor(const EstimatorSpec& spec, std::uint64_t seed = 1);

/// Builds the named estimator (graph | pf | eskf | multilateration) from s: the one construction site of every
/// estimator. The constructors check the parameters and throw with every problem listed.
std::unique_ptr<StreamEstimator> makeEstimator(const std::string& name, const EstimatorSettings& s);

/// Build an estimator by name (graph | pf | eskf | multilateration) for the base stations spec.stations, with
/// settings "key" -> "value" overriding the defaults (the keys are the fields of PfParams / EskfParams /
/// MultilaterationParams, e.g. particles, acc_noise, range_sigma_scale, or the graph's with refine_iterations;
/// settingKeys(name) lists them). Throws std::invalid_argument on an unknown name, key or a bad value.
std::unique_ptr<StreamEstimator> makeStreamEstimator(const std::string& name, const EstimatorSpec& spec,
                                                     const std::map<std::string, std::string>& settings = {},
                                                     std::uint64_t seed = 1);
std::vector<std::string> settingKeys(const std::string& name);

}  // namespace pipeline
}  // namespace til
