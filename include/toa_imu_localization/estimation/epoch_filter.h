/// @file epoch_filter.h
/// @brief What the baselines share: their input parameters (the same checks and grid as the graph estimator's,
///        applied by pipeline::InputSequencer) and the per-epoch call. A derived filter sees one advance() per epoch
///        with the IMU pieces of the interval since the previous epoch and the ranges of this epoch.
#pragma once

#include <optional>

#include "toa_imu_localization/backend/preintegration.h"
#include "toa_imu_localization/common/param_table.h"
#include "toa_imu_localization/estimation/stream_estimator.h"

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
  EpochGridParams grid() const;
  /// The settable fields (ROS parameters and offline settings): the grid, checks and IMU noise keys.
  ParamTable table();
};

/// The IMU noise keys shared by every estimator's table (gyro/acc noise density and random walk, gravity_mps2).
ParamTable imuNoiseTable(backend::ImuNoiseParams* imu);

class EpochFilterBase : public StreamEstimator {
 public:
  explicit EpochFilterBase(const EpochInputParams& p);
  /// The grid of inputParams(), accepting the measurement types of acceptedTypes() (others are rejected by the
  /// sequencer, counted as range_type_unsupported).
  EpochGridParams gridParams() const override {
    EpochGridParams g = in_.grid();
    g.accepted_types = acceptedTypes();
    return g;
  }
  /// The measurement types the filter models: ranges of d (TOA, RTT) unless a filter says more.
  virtual MeasurementTypeSet acceptedTypes() const { return kRangeTypes; }
  void initialize(const NavState& x0) override;
  bool initialized() const override { return initialized_; }
  std::optional<StreamUpdate> step(const Epoch& e) override;
  std::vector<NavState> trajectory() const override { return trajectory_; }
  const EpochInputParams& inputParams() const { return in_; }
  const std::map<int, Vec3>& stations() const { return bs_by_id_; }

 protected:
  /// Called once by initialize().
  virtual void start(const NavState& x0) = 0;
  /// Advance over [t - sum(dt), t] with the IMU pieces, then use the ranges of epoch t. Return the state at t, or
  /// nothing if the filter has no estimate at t (a failed multilateration fix). status: "ok" or a reason.
  virtual std::optional<NavState> advance(double t, const std::vector<ImuPiece>& imu,
                                          const std::vector<RangeMeasurement>& ranges, std::string* status) = 0;
  /// Count a fault and warn (rate-limited).
  void reject(const std::string& reason, const std::string& detail) { fault(reason, detail); }

 private:
  EpochInputParams in_;
  std::map<int, Vec3> bs_by_id_;
  bool initialized_ = false;
  std::vector<NavState> trajectory_;

 protected:
  size_t ranges_at_start_ = 0;  ///< ranges of epoch 0 (the given initial state), accepted and not used
};

}  // namespace baseline
}  // namespace til
