/// @file toa_config.h
/// @brief Validated configuration of the TOA signal layer: scenario (numerology, PRS, channel, SNR, detector) and
/// the base-station set with per-BS PRS ID and comb offset. Scenarios are loaded from config/scenarios/NAME.yaml
/// (flat 'key: value' YAML read with yaml-cpp, unknown keys are errors), the base stations from a deployment file
/// (common/deployment.h); every loader throws ConfigError listing all problems.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/common/yaml_fields.h"
#include "toa_imu_localization/radio/channel.h"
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

/// One scenario: everything but the BS set.
struct ScenarioConfig {
  std::string name = "mmmagic_indoor_los";
  PrsConfig prs;
  ChannelParams channel;
  double snr_db = 10.0;       ///< SNR per PRS resource element (docs/radio.md), >= 0 dB
  DetectorConfig detector;
  double max_range_m = 60.0;  ///< largest BS-receiver distance to support; max_range/c + max excess delay < CP
  double min_range_m = 0.5;   ///< smallest BS-receiver distance accepted (a BS at the receiver is an error)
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
/// Problems of a BS set under a PRS configuration (ids, distinct PRS identities, comb offsets within the
/// scenario's comb size): til::stationProblems with prs.comb_size, each named "BS<id>: ".
std::vector<std::string> validateBaseStations(const std::vector<RadioBaseStation>& bss, const PrsConfig& prs);

}  // namespace til::radio
