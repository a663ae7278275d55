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
  bool initialized() const override { return est_.initialized(); }
  std::optional<StreamUpdate> step(const Epoch& e) override;
  void finish() override;
  std::vector<NavState> trajectory() const override { return est_.smoothed(); }
  std::optional<NavState> propagated(const std::vector<ImuPiece>& since) const override { return est_.propagated(since); }
  MatX poseCovariance() const override { return est_.newestPoseCovariance(); }
  MatX poseVelocityCovariance() const override { return est_.newestPoseVelocityCovariance(); }
  std::map<std::string, double> diagnostics() const override;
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

/// Names accepted by makeStreamEstimator.
const std::vector<std::string>& streamEstimatorNames();

/// What every estimator is built from: the deployment's stations, the graph's parameters (whose IMU densities,
/// node rate and input limits the filters share) and the graph's final Gauss-Newton refinement.
struct EstimatorSpec {
  std::vector<StationConfig> stations;
  EstimatorParams graph;  ///< base_stations is overwritten from stations
  int refine_iterations = 10;
};

/// Build an estimator by name (graph | pf | eskf | multilateration) for the base stations spec.stations, with
/// settings "key" -> "value" overriding the defaults (the keys are the fields of PfParams / EskfParams /
/// MultilaterationParams, e.g. particles, acc_noise, range_sigma_scale; settingKeys(name) lists them). Throws
/// std::invalid_argument on an unknown name, key or a bad value.
std::unique_ptr<StreamEstimator> makeStreamEstimator(const std::string& name, const EstimatorSpec& spec,
                                                     const std::map<std::string, std::string>& settings = {},
                                                     std::uint64_t seed = 1);
std::vector<std::string> settingKeys(const std::string& name);

}  // namespace pipeline
}  // namespace til
