/// @file stream_estimator.h
/// @brief The common face of every estimator that consumes the IMU + range stream: the factor-graph estimator
///        (through GraphStreamEstimator) and the baselines (particle filter, ESKF, multilateration). The offline
///        runner (runOfflineWith), the comparison tools and the tests drive them all through this interface.
///        Header-only (the baselines implement it in til_baseline, which sits below til_pipeline).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "toa_imu_localization/common/reject_counter.h"
#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/pipeline/estimator.h"

namespace til {
namespace pipeline {

/// One output of an estimator: its state at an epoch right after processing it (the online estimate).
struct StreamUpdate {
  double t_s = 0.0;
  NavState state;
  double time_ms = 0.0;     ///< compute time of this update (propagation over the interval + measurement update)
  size_t num_ranges = 0;    ///< ranges used by this update
  std::string status = "ok";
};

class StreamEstimator {
 public:
  virtual ~StreamEstimator() = default;
  /// Short name: graph, pf, eskf, multilateration.
  virtual std::string name() const = 0;
  /// Start at x0 (the first ground-truth pose and velocity, as the graph estimator).
  virtual void initialize(const NavState& x0) = 0;
  virtual bool initialized() const = 0;
  /// Feed one IMU sample; returns the updates it completed (zero or more).
  virtual std::vector<StreamUpdate> addImu(const ImuSample& s) = 0;
  /// Feed one range; false if rejected (the reason is counted in rejected()).
  virtual bool addRange(const RangeMeasurement& r) = 0;
  /// End of the stream: final refinement (graph), nothing for filters.
  virtual void finish() {}
  /// The final trajectory: the smoothed one for the graph, the filter's own (= online) estimates for the others.
  virtual std::vector<NavState> trajectory() const = 0;
  /// False when the estimator has no attitude (multilateration): rotation metrics are not applicable.
  virtual bool hasOrientation() const { return true; }
  /// Rejected inputs and detected faults by reason (same names as the graph estimator's where they apply).
  virtual const RejectCounter& rejected() const = 0;
  /// Estimator-specific numbers for the report (e.g. particle count, weight collapses, failed fixes).
  virtual std::map<std::string, double> diagnostics() const { return {}; }
  /// Rate-limited warnings (RejectCounter::add decides).
  void setWarningHandler(std::function<void(const std::string&)> h) { warn_ = std::move(h); }

 protected:
  std::function<void(const std::string&)> warn_;
};

}  // namespace pipeline
}  // namespace til
