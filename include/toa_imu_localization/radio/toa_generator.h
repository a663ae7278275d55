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
#include <limits>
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

/// Receiver antenna state at one TOA epoch (common/types.h).
using til::ReceiverState;

/// Epoch stamps t0 + k / rate_hz within the trajectory; positions interpolated linearly between the bracketing
/// ground-truth samples, velocity = difference of those two consecutive poses over their time step (as the
/// paper). The antenna position is the body pose composed with antenna_in_body (mrpt::poses::CPose3D).
std::vector<ReceiverState> sampleTrajectory(const Trajectory& gt, double rate_hz, const Vec3& antenna_in_body = Vec3::Zero());

/// Received PRS per subcarrier: y_k = H_k x_k + w_k, w_k ~ CN(0, 10^(-snr_db/10)) i.i.d. (the SNR definition of
/// docs/radio.md: unit-power channel and |x_k| = 1 give SNR = E|H_k x_k|^2 / E|w_k|^2 per resource element).
void receivePrs(const std::vector<cd>& H, const PrsGrid& grid, double snr_db, RandomStream& noise, std::vector<cd>& y);

/// Full diagnostic result of one BS at one epoch (one measurement report).
struct ToaDiagnostics {
  RangeMeasurement meas;
  Detection detection;
  std::vector<ChannelPath> paths;     ///< the channel taps used
  std::vector<cd> profile;            ///< correlation profile R[n] (only if requested)
  // Report fields (docs/radio.md "Measurement reports"); NaN where a model is off.
  bool los = true;                    ///< true LOS state of the link
  int blocking_obstacles = 0;         ///< geometry mode: obstacles crossed by the direct path
  double snr_db = 0.0;                ///< SNR per resource element of the link (configured or link budget) [dB]
  double path_snr_db = 0.0;           ///< measured SNR per RE of the detected path (|R|^2 / noise / num_sc) [dB]
  double rsrp_dbm = std::numeric_limits<double>::quiet_NaN();      ///< received power per RE [dBm] (link budget)
  double path_loss_db = std::numeric_limits<double>::quiet_NaN();  ///< path loss + shadow fading [dB]
  double first_path_excess_m = 0.0;   ///< true excess delay of the first path with power, times c [m]
  double toa_range_m = 0.0;           ///< detected c * TOA before clock errors [m]
  double rx_clock_offset_ns = 0.0;    ///< receiver clock offset at the epoch [ns]
  double bs_clock_offset_ns = 0.0;    ///< BS synchronisation error at the epoch (constant + jitter) [ns]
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
  /// The measurement reports of one epoch, of the scenario's measurement_type: one per BS for toa / pseudorange /
  /// rtt, one per BS other than the reference for tdoa (meas.ref_bs_id = the reference; the report's link fields
  /// are those of the measured BS). generateEpoch returns their .meas.
  std::vector<ToaDiagnostics> generateReports(double t_s, const Vec3& p_rx_in_world, const Vec3& v_rx_in_world);
  /// One BS (index into config().base_stations) with diagnostics; with_profile copies the correlation profile.
  ToaDiagnostics generateOne(size_t bs_index, double t_s, const Vec3& p_rx_in_world, const Vec3& v_rx_in_world,
                             bool with_profile = false);
  /// The whole series at epoch_rate_hz from a ground-truth trajectory (epoch-major, BS in config order). Checks
  /// every epoch's geometry first and throws ConfigError listing the problems before generating anything.
  std::vector<RangeMeasurement> generateSeries(const Trajectory& gt);
  /// Geometry problems of a receiver track (BS at the receiver, delays beyond the CP), empty if fine.
  std::vector<std::string> checkTrack(const std::vector<ReceiverState>& track) const;

  const ToaGeneratorConfig& config() const { return cfg_; }
  /// The LOS state of BS index bs_index at receiver position p (the los_mode of the scenario).
  bool losState(size_t bs_index, const Vec3& p_rx_in_world, int* blocking = nullptr, double* penetration_db = nullptr) const;
  /// Receiver clock offset at t [ns] (random walk of offset and drift anchored at the first epoch asked for).
  double rxClockOffsetNs(double t_s);
  /// Synchronisation error of BS index bs_index at t [ns]: its constant (deployment + drawn) plus jitter.
  double bsClockOffsetNs(size_t bs_index, double t_s) const;
  /// CRLB of the range std [m] for this configuration in pure LOS at the configured SNR.
  double crlbRangeStdM() const;

 private:
  struct Link;
  ToaGeneratorConfig cfg_;
  std::vector<std::unique_ptr<Link>> links_;
  std::unique_ptr<Correlator> corr_;
  std::vector<cd> h_, y_;
  // Receiver clock: offset [ns] and drift [ppb] on a grid of kClockStepS from clk_t0_.
  bool clk_init_ = false;
  double clk_t0_ = 0.0;
  std::vector<double> clk_off_, clk_drift_;
  std::unique_ptr<RandomStream> clk_rs_;
  ToaDiagnostics detectLink(size_t bs_index, double t_s, const Vec3& p, const Vec3& v, bool with_profile,
                            std::uint64_t noise_key);
};

}  // namespace til::radio
