/// @file epoch_filter.h
/// @brief Shared input handling of the baselines: the same input checks and rejection reasons as the graph
///        estimator (pipeline/estimator.h), IMU samples held constant and split at a fixed epoch grid (the graph's
///        node grid, 10 Hz by default), ranges attached to the epoch at their time. A derived filter sees one call
///        per epoch with the IMU samples of the interval since the previous epoch and the ranges of this epoch.
#pragma once

#include <deque>
#include <optional>

#include "toa_imu_localization/backend/preintegration.h"
#include "toa_imu_localization/pipeline/stream_estimator.h"

namespace til {
namespace baseline {

struct EpochInputParams {
  backend::ImuNoiseParams imu;               ///< gravity and the sensor's nominal noise densities
  double epoch_rate_hz = 10.0;               ///< output / update grid (the graph's node rate)
  double range_time_tolerance_s = 0.0026;    ///< max |t_range - t_epoch| to attach a range [s]
  double range_sigma_floor_m = 0.01;         ///< ranges with a smaller (or missing) sigma get this one [m]
  double max_range_m = 1000.0;               ///< ranges beyond this are rejected [m]
  double max_imu_gap_s = 0.1;                ///< an IMU gap longer than this is counted (and bridged) [s]
  std::vector<BaseStation> base_stations;  ///< the deployment's positions (positionsOf(loadStations(file))); required
  std::vector<std::string> validate() const;
};

/// One IMU sample held over dt (a piece of an epoch interval).
struct ImuPiece {
  double dt_s;
  Vec3 gyro, acc;
};

class EpochFilterBase : public pipeline::StreamEstimator {
 public:
  explicit EpochFilterBase(const EpochInputParams& p);
  void initialize(const pipeline::NavState& x0) override;
  bool initialized() const override { return initialized_; }
  std::vector<pipeline::StreamUpdate> addImu(const ImuSample& s) override;
  bool addRange(const RangeMeasurement& r) override;
  std::vector<pipeline::NavState> trajectory() const override { return trajectory_; }
  const RejectCounter& rejected() const override { return rejected_; }
  const EpochInputParams& inputParams() const { return in_; }
  const std::map<int, Vec3>& stations() const { return bs_by_id_; }

 protected:
  /// Called once by initialize().
  virtual void start(const pipeline::NavState& x0) = 0;
  /// Advance over [t - sum(dt), t] with the IMU pieces, then use the ranges of epoch t. Return the state at t, or
  /// nothing if the filter has no estimate at t (a failed multilateration fix). status: "ok" or a reason.
  virtual std::optional<pipeline::NavState> step(double t, const std::vector<ImuPiece>& imu,
                                                 const std::vector<RangeMeasurement>& ranges, std::string* status) = 0;
  /// Count a rejection / fault and warn (rate-limited).
  void reject(const std::string& reason, const std::string& detail);

 private:
  EpochInputParams in_;
  std::map<int, Vec3> bs_by_id_;
  bool initialized_ = false;
  double t0_ = 0.0, cursor_ = 0.0;
  size_t next_epoch_ = 1;
  std::optional<ImuSample> last_imu_;
  std::vector<ImuPiece> pieces_;
  std::deque<RangeMeasurement> pending_;
  std::vector<pipeline::NavState> trajectory_;
  RejectCounter rejected_;

 protected:
  size_t ranges_at_start_ = 0;  ///< ranges of epoch 0 (the given initial state), accepted and not used
};

}  // namespace baseline
}  // namespace til
