/// @file toa_config.h
/// @brief Validated configuration of the TOA signal layer: scenario (numerology, PRS, channel, SNR, detector) and
/// the base-station set with per-BS PRS ID and comb offset. Scenarios are loaded from config/scenarios/NAME.yaml
/// (flat 'key: value' YAML read with yaml-cpp, unknown keys are errors), the base stations from a deployment file
/// (common/deployment.h); every loader throws ConfigError listing all problems.
#pragma once

#include <cstdint>
#include <istream>
#include <string>
#include <vector>

#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/common/yaml_fields.h"
#include "toa_imu_localization/radio/channel.h"
#include "toa_imu_localization/radio/environment.h"
#include "toa_imu_localization/radio/propagation.h"
#include "toa_imu_localization/radio/prs.h"

namespace til::radio {

/// Error from the config readers/validators; what() lists every problem found.
using til::ConfigError;
using til::throwIfProblems;

/// Peak detection mode.
enum class DetectionMode {
  kPaper,    ///< first local maximum above the threshold, integer-sample resolution (the paper)
  kRefined,  ///< the same peak, refined to sub-sample delay by maximising |R(tau)|^2 of the band-limited correlation
};
/// "paper" / "refined" -> mode; throws ConfigError naming the parameter otherwise.
DetectionMode parseDetectionMode(const std::string& s);
const char* toString(DetectionMode m);

/// First-peak detector. threshold = max(peak * 10^(threshold_rel_peak_db/20), noise_rms * 10^(threshold_above_noise_db/20))
/// on the correlation magnitude; the first local maximum at or above it within [0, CP] is the TOA.
struct DetectorConfig {
  double threshold_rel_peak_db = -13.0;   ///< relative to the strongest correlation peak (amplitude dB, <= 0)
  double threshold_above_noise_db = 13.0; ///< relative to the estimated noise rms of the profile (amplitude dB)
  int refine_iterations = 6;              ///< Newton steps of the refined mode
  /// Taper applied across the band before the IFFT of the detection profile: "none" (rectangular, -13 dB
  /// sidelobes), "hamming" (-43 dB) or "blackman" (-58 dB). The refinement always uses the untapered spectrum
  /// (the maximum-likelihood estimator for a single path).
  std::string spectral_window = "none";
  /// Per-measurement sigma: sqrt(crlb^2 + multipath_sigma_m^2 [+ sample^2/12 in paper mode]), crlb from the
  /// measured peak SNR. multipath_sigma_m is calibrated per scenario from the refined-mode error (docs/radio.md).
  double multipath_sigma_m = 0.0;
  std::vector<std::string> validate() const;
};

/// How the LOS / NLOS state of each link is decided.
enum class LosMode {
  kAlways,       ///< every link LOS (the paper)
  kStatistical,  ///< TR 38.901 §7.4.2 LOS probability of `propagation`, spatially consistent (§7.6.3.1)
  kGeometry,     ///< ray casting BS antenna -> receiver antenna through the scenario's environment file
};
/// "always" / "statistical" / "geometry"; false for an unknown name.
bool parseLosMode(const std::string& s, LosMode* out);
const char* toString(LosMode m);

/// Link budget -> SNR per resource element (docs/radio.md "Link budget"). Off: the fixed snr_db of the scenario.
/// SNR_RE = P_tx - 10 log10(12 num_rb) + G_BS + G_UE - PL(d) - SF - (-174 + 10 log10(SCS) + NF) [dB].
struct LinkBudgetConfig {
  bool enabled = false;
  double tx_power_dbm = 23.0;         ///< total BS transmit power over the carrier [dBm] (deployment: per BS)
  double bs_antenna_gain_dbi = 0.0;   ///< BS antenna gain [dBi] (deployment: per BS)
  double ue_antenna_gain_dbi = 0.0;   ///< receiver antenna gain [dBi]
  double noise_figure_db = 9.0;       ///< receiver noise figure [dB]
  bool shadow_fading = true;          ///< log-normal shadow fading of Table 7.4.1-1, spatially consistent
  double sf_decorrelation_los_m = 10.0;   ///< SF decorrelation distance in LOS [m] (Table 7.5-6: InH 10, InF 10)
  double sf_decorrelation_nlos_m = 6.0;   ///< ... in NLOS [m] (Table 7.5-6: InH 6, InF 10)
};

/// Receiver and BS clocks (docs/radio.md "Clocks"). All zero: perfect clocks.
struct ClockConfig {
  double rx_offset_ns = 0.0;        ///< receiver clock offset at the first epoch [ns]
  double rx_drift_ppb = 0.0;        ///< receiver clock drift at the first epoch [ppb = ns/s]
  double rx_offset_rw_ns = 0.0;     ///< offset random walk [ns / sqrt(s)]
  double rx_drift_rw_ppb = 0.0;     ///< drift random walk [ppb / sqrt(s)]
  double bs_offset_std_ns = 0.0;    ///< per-BS constant synchronisation error drawn per seed, std [ns] (added to
                                    ///< the deployment's clock_offset_ns)
  double bs_jitter_ns = 0.0;        ///< per-BS, per-epoch synchronisation jitter std [ns]
  double rtt_turnaround_us = 0.0;   ///< RTT: receiver turnaround time measured with the drifting clock [us]
  bool any() const {
    return rx_offset_ns != 0 || rx_drift_ppb != 0 || rx_offset_rw_ns != 0 || rx_drift_rw_ppb != 0 ||
           bs_offset_std_ns != 0 || bs_jitter_ns != 0 || rtt_turnaround_us != 0;
  }
  std::vector<std::string> validate() const;
};

/// One scenario: everything but the BS set.
struct ScenarioConfig {
  std::string name = "mmmagic_indoor_los";
  PrsConfig prs;
  ChannelParams channel;
  double snr_db = 10.0;       ///< SNR per PRS resource element (docs/radio.md), >= 0 dB
  DetectorConfig detector;
  double max_range_m = 60.0;  ///< largest BS-receiver distance to support; max_range/c + max excess delay < CP
  double min_range_m = 0.5;   ///< smallest BS-receiver distance accepted (a BS at the receiver is an error)
  // --- realistic radio layer (every default reproduces the paper's LOS scenarios) ---
  PropagationModel propagation = PropagationModel::kNone;  ///< path loss and LOS probability (TR 38.901)
  InfClutter clutter;                                      ///< InF clutter (LOS probability of InF)
  LinkBudgetConfig link_budget;
  LosMode los_mode = LosMode::kAlways;
  double los_decorrelation_m = 10.0;  ///< correlation distance of the LOS state (§7.6.3.1; InF: d_clutter / 2)
  std::string environment_file;       ///< geometry mode: the environment file (resolved path)
  Environment environment;            ///< geometry mode: the loaded environment
  ChannelParams nlos_channel;         ///< channel of a blocked link (nlos = true)
  double nlos_multipath_sigma_m = 0.0;  ///< multipath term of the sigma of an NLOS link [m]
  double nlos_direct_path_loss_db = 30.0;  ///< statistical mode: direct path of an NLOS link, below the clusters
                                           ///< [dB] (> 60: none); geometry mode uses the obstacles' losses
  ClockConfig clocks;
  MeasurementType measurement_type = MeasurementType::kToa;  ///< what the generator emits
  int tdoa_reference_bs = 0;          ///< id of the TDOA reference BS (0: the first BS of the set)
  /// True if any model beyond the paper's is on.
  bool realistic() const {
    return link_budget.enabled || los_mode != LosMode::kAlways || clocks.any() ||
           measurement_type != MeasurementType::kToa;
  }
  std::vector<std::string> validate() const;
};

/// A base station of the radio layer: position plus its PRS identity (.bs, .prs_id, .comb_offset), as in the
/// deployment file.
using RadioBaseStation = til::StationConfig;

/// Directory of the scenario YAMLs in the source tree (TIL_SOURCE_DIR/config/scenarios when built from the tree).
std::vector<std::string> knownScenarioNames(const std::string& scenario_dir);
/// Load a scenario by name from scenario_dir/NAME.yaml; unknown names list the available ones.
ScenarioConfig loadScenario(const std::string& scenario_dir, const std::string& name);
/// Load a scenario YAML file (keys as in config/scenarios/*.yaml; unknown keys are errors). Validates.
ScenarioConfig loadScenarioFile(const std::string& path);
/// The same on a scenario's YAML text in a stream; name stands for the file (its stem is the default name, a
/// relative environment_file is resolved against its folder).
ScenarioConfig loadScenario(std::istream& in, const std::string& name);
/// Problems of a BS set under a PRS configuration (ids, distinct PRS identities, comb offsets within the
/// scenario's comb size): til::stationProblems with prs.comb_size, each named "BS<id>: ".
std::vector<std::string> validateBaseStations(const std::vector<RadioBaseStation>& bss, const PrsConfig& prs);

}  // namespace til::radio
