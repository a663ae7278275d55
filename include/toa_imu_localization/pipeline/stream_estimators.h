/// @file stream_estimators.h
/// @brief Every estimator behind StreamEstimator, by name, and the offline runner that feeds any of them
///        the same stream as runOffline feeds the graph estimator.
#pragma once

#include <map>
#include <memory>
#include <string>

#include "toa_imu_localization/baseline/eskf.h"
#include "toa_imu_localization/baseline/multilateration.h"
#include "toa_imu_localization/baseline/particle_filter.h"
#include "toa_imu_localization/pipeline/offline_run.h"
#include "toa_imu_localization/common/stream_estimator.h"
#include "toa_imu_localization/pipeline/input_sequencer.h"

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

/// Build an estimator by name (graph | pf | eskf | multilateration) for the base stations opt.stations, with
/// settings "key" -> "value" overriding the defaults (the keys are the fields of PfParams / EskfParams /
/// MultilaterationParams, e.g. particles, acc_noise, range_sigma_scale; settingKeys(name) lists them). Throws
/// std::invalid_argument on an unknown name, key or a bad value.
std::unique_ptr<StreamEstimator> makeStreamEstimator(const std::string& name, const OfflineOptions& opt,
                                                     const std::map<std::string, std::string>& settings = {},
                                                     std::uint64_t seed = 1);
std::vector<std::string> settingKeys(const std::string& name);

struct StreamRunResult {
  size_t errors = 0;                 ///< estimator failures (InputSequencer: counted, restarted)
  bool failed = false;               ///< the estimator could not go on
  Trajectory trajectory;             ///< final trajectory (smoothed for the graph, the filter's estimates otherwise)
  Trajectory online;                 ///< state right after each update
  std::vector<double> update_ms;     ///< per update
  std::vector<std::string> update_status;
  std::vector<RangeMeasurement> ranges;  ///< every range generated
  FaultCounts faults;                ///< what opt.faults removed or changed
  size_t epochs_skipped_gt_gap = 0;
  std::map<std::string, size_t> rejected;
  std::map<std::string, double> diagnostics;
  bool has_orientation = true;
  NavState initial;
  double finish_ms = 0.0;            ///< time of finish() (the graph's final refinement)
};

/// Feed est (not initialised yet) with the dataset's IMU, ground truth and the source's ranges through the
/// InputSequencer, in the order a bag of the dataset plays them (feedAsBag), exactly as runOffline feeds the graph.
StreamRunResult runOfflineWith(const Dataset& data, const OfflineOptions& opt, const RangeSource& source,
                               StreamEstimator& est);

}  // namespace pipeline
}  // namespace til
