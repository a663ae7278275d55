/// @file toa_generator.h
/// @brief Ground truth -> 5G NR TOA ranges: per BS and epoch, geometry -> DL-PRS -> multipath channel -> noise ->
/// matched filter -> first-peak detection (paper or refined mode). The API the offline tools, the estimator
/// pipeline and the ROS node call. ROS-free.
///
/// Signal model per BS and epoch (docs/radio.md): Y_k = H_k X_k + W_k on every PRS resource element k of one comb
/// cycle (K_comb symbols, each subcarrier once), W_k ~ CN(0, 10^(-snr_db/10)) with the channel normalised to unit
/// average power; this equals the sampled OFDM signal after CP removal and FFT as long as every delay is inside
/// the CP (checked when the configuration is loaded). The correlation profile is IFFT_N(Y conj(X)) / num_sc.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/radio/channel.h"
#include "toa_imu_localization/radio/correlator.h"
#include "toa_imu_localization/radio/prs.h"
#include "toa_imu_localization/radio/rng.h"
#include "toa_imu_localization/radio/toa_config.h"

namespace til::radio {

/// Everything the generator needs; validate() returns every problem.
struct ToaGeneratorConfig {
  ScenarioConfig scenario;                                          ///< numerology, PRS, channel, SNR, detector
  DetectionMode mode = DetectionMode::kPaper;                       ///< detector mode
  std::vector<RadioBaseStation> base_stations;  ///< BS set, e.g. loadStations(deployment file); must not be empty
  std::uint64_t seed = 1;                                           ///< run seed (channel and noise streams)
  double epoch_rate_hz = 5.0;                                       ///< TOA rate of generateSeries [Hz]
  Vec3 antenna_in_body = Vec3::Zero();                              ///< receiver antenna offset in the body frame [m]
  std::vector<std::string> validate() const;
};

/// Receiver antenna state at one TOA epoch.
struct ReceiverState {
  double t_s = 0.0;
  Vec3 p_rx_in_world = Vec3::Zero();  ///< antenna position [m]
  Vec3 v_rx_in_world = Vec3::Zero();  ///< antenna velocity [m/s] (differenced ground truth)
};

/// Epoch stamps t0 + k / rate_hz within the trajectory; positions interpolated linearly between the bracketing
/// ground-truth samples, velocity = difference of those two consecutive poses over their time step (as the
/// paper). The antenna position is the body pose composed with antenna_in_body (mrpt::poses::CPose3D).
std::vector<ReceiverState> sampleTrajectory(const Trajectory& gt, double rate_hz, const Vec3& antenna_in_body = Vec3::Zero());

/// Received PRS per subcarrier: y_k = H_k x_k + w_k, w_k ~ CN(0, 10^(-snr_db/10)) i.i.d. (the SNR definition of
/// docs/radio.md: unit-power channel and |x_k| = 1 give SNR = E|H_k x_k|^2 / E|w_k|^2 per resource element).
void receivePrs(const std::vector<cd>& H, const PrsGrid& grid, double snr_db, RandomStream& noise, std::vector<cd>& y);

/// Full diagnostic result of one BS at one epoch.
struct ToaDiagnostics {
  RangeMeasurement meas;
  Detection detection;
  std::vector<ChannelPath> paths;     ///< the channel taps used
  std::vector<cd> profile;            ///< correlation profile R[n] (only if requested)
};

class ToaGenerator {
 public:
  /// Validates cfg (throws ConfigError listing every problem) and builds the PRS grids and channels.
  explicit ToaGenerator(const ToaGeneratorConfig& cfg);
  ~ToaGenerator();

  /// One TOA epoch: a measurement per configured BS (config order). Depends only on (config, t_s, p, v), not on
  /// the call order: the noise stream of (seed, BS, epoch) is seeded from t_s. Throws std::invalid_argument if a
  /// BS is closer than min_range_m or farther than max_range_m.
  std::vector<RangeMeasurement> generateEpoch(double t_s, const Vec3& p_rx_in_world, const Vec3& v_rx_in_world);
  /// One BS (index into config().base_stations) with diagnostics; with_profile copies the correlation profile.
  ToaDiagnostics generateOne(size_t bs_index, double t_s, const Vec3& p_rx_in_world, const Vec3& v_rx_in_world,
                             bool with_profile = false);
  /// The whole series at epoch_rate_hz from a ground-truth trajectory (epoch-major, BS in config order). Checks
  /// every epoch's geometry first and throws ConfigError listing the problems before generating anything.
  std::vector<RangeMeasurement> generateSeries(const Trajectory& gt);
  /// Geometry problems of a receiver track (BS at the receiver, delays beyond the CP), empty if fine.
  std::vector<std::string> checkTrack(const std::vector<ReceiverState>& track) const;

  const ToaGeneratorConfig& config() const { return cfg_; }
  /// CRLB of the range std [m] for this configuration in pure LOS at the configured SNR.
  double crlbRangeStdM() const;

 private:
  struct Link;
  ToaGeneratorConfig cfg_;
  std::vector<std::unique_ptr<Link>> links_;
  std::unique_ptr<Correlator> corr_;
  std::vector<cd> h_, y_;
};

}  // namespace til::radio
