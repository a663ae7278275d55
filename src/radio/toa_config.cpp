// Loading and validation of the radio configuration (scenario YAMLs, base-station set).
#include "toa_imu_localization/radio/toa_config.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace til::radio {

namespace fs = std::filesystem;

DetectionMode parseDetectionMode(const std::string& s) {
  if (s == "paper") return DetectionMode::kPaper;
  if (s == "refined") return DetectionMode::kRefined;
  throw ConfigError("mode = '" + s + "': must be 'paper' or 'refined'");
}

const char* toString(DetectionMode m) { return m == DetectionMode::kPaper ? "paper" : "refined"; }

std::vector<std::string> DetectorConfig::validate() const {
  std::vector<std::string> p;
  if (!(threshold_rel_peak_db <= 0.0 && threshold_rel_peak_db > -60.0))
    p.push_back("threshold_rel_peak_db = " + std::to_string(threshold_rel_peak_db) + ": must be in (-60, 0] dB");
  if (!(threshold_above_noise_db >= 0.0 && threshold_above_noise_db < 60.0))
    p.push_back("threshold_above_noise_db = " + std::to_string(threshold_above_noise_db) + ": must be in [0, 60) dB");
  if (spectral_window != "none" && spectral_window != "hamming" && spectral_window != "blackman")
    p.push_back("spectral_window = '" + spectral_window + "': must be none, hamming or blackman");
  if (refine_iterations < 0 || refine_iterations > 50)
    p.push_back("refine_iterations = " + std::to_string(refine_iterations) + ": must be in 0..50");
  if (!(multipath_sigma_m >= 0.0 && std::isfinite(multipath_sigma_m)))
    p.push_back("multipath_sigma_m must be finite and >= 0 m");
  return p;
}

std::vector<std::string> ScenarioConfig::validate() const {
  std::vector<std::string> p;
  for (const auto& s : prs.validate()) p.push_back(s);
  for (const auto& s : channel.validate()) p.push_back(s);
  for (const auto& s : detector.validate()) p.push_back(s);
  if (!std::isfinite(snr_db)) p.push_back("snr_db is not a finite number");
  else if (snr_db < 0.0)
    p.push_back("snr_db = " + std::to_string(snr_db) + ": must be >= 0 dB (the detector thresholds assume a positive per-RE SNR)");
  if (!(min_range_m > 0.0)) p.push_back("min_range_m must be > 0 m");
  if (!(max_range_m > min_range_m)) p.push_back("max_range_m must be > min_range_m");
  if (prs.validate().empty() && std::isfinite(max_range_m)) {
    const double excess = channel.multipath ? channel.max_excess_delay_ns * 1e-9 : 0.0;
    const double delay = max_range_m / til::kSpeedOfLight + excess;
    if (!(delay < prs.cpDurationS()))
      p.push_back("max_range_m = " + std::to_string(max_range_m) + " m with max_excess_delay_ns = " +
                  std::to_string(channel.multipath ? channel.max_excess_delay_ns : 0.0) + " ns: largest delay " +
                  std::to_string(delay * 1e9) + " ns is beyond the cyclic prefix (" +
                  std::to_string(prs.cpDurationS() * 1e9) + " ns = " + std::to_string(prs.cpSamples()) +
                  " samples): the FFT correlator would wrap it");
  }
  return p;
}

std::vector<std::string> knownScenarioNames(const std::string& dir) {
  std::vector<std::string> names;
  if (fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".yaml") names.push_back(e.path().stem().string());
  std::sort(names.begin(), names.end());
  return names;
}

ScenarioConfig loadScenario(const std::string& dir, const std::string& name) {
  const fs::path f = fs::path(dir) / (name + ".yaml");
  if (!fs::exists(f)) {
    std::string known;
    for (const auto& n : knownScenarioNames(dir)) known += (known.empty() ? "" : ", ") + n;
    throw ConfigError("scenario = '" + name + "': unknown scenario name (no " + f.string() + "); known: " +
                      (known.empty() ? "(none)" : known));
  }
  return loadScenarioFile(f.string());
}

ScenarioConfig loadScenarioFile(const std::string& path) {
  YamlFields y(loadYamlFile(path), path);
  ScenarioConfig s;
  s.name = fs::path(path).stem().string();
  y.get("name", s.name);
  y.get("scs_khz", s.prs.scs_khz);
  y.get("num_rb", s.prs.num_rb);
  y.get("fft_size", s.prs.fft_size);
  y.get("comb_size", s.prs.comb_size);
  y.get("num_symbols", s.prs.num_symbols);
  y.get("start_symbol", s.prs.start_symbol);
  y.get("slot", s.prs.slot);
  y.get("snr_db", s.snr_db);
  y.get("max_range_m", s.max_range_m);
  y.get("min_range_m", s.min_range_m);
  ChannelParams& c = s.channel;
  y.get("carrier_ghz", c.carrier_ghz);
  y.get("multipath", c.multipath);
  y.get("ds_mu_a", c.ds_mu_a);
  y.get("ds_mu_b", c.ds_mu_b);
  y.get("ds_mu_c", c.ds_mu_c);
  y.get("ds_freq_offset_ghz", c.ds_freq_offset_ghz);
  y.get("ds_sigma_a", c.ds_sigma_a);
  y.get("ds_sigma_b", c.ds_sigma_b);
  y.get("kf_mu_a", c.kf_mu_a);
  y.get("kf_mu_b", c.kf_mu_b);
  y.get("kf_mu_c", c.kf_mu_c);
  y.get("kf_sigma_a", c.kf_sigma_a);
  y.get("kf_sigma_b", c.kf_sigma_b);
  y.get("rho_ds_kf", c.rho_ds_kf);
  y.get("num_clusters", c.num_clusters);
  y.get("num_subpaths", c.num_subpaths);
  y.get("los_is_first_path", c.los_is_first_path);
  y.get("r_tau", c.r_tau);
  y.get("zeta_db", c.zeta_db);
  y.get("ds_decorrelation_m", c.ds_decorrelation_m);
  y.get("kf_decorrelation_m", c.kf_decorrelation_m);
  y.get("max_excess_delay_ns", c.max_excess_delay_ns);
  DetectorConfig& d = s.detector;
  y.get("threshold_rel_peak_db", d.threshold_rel_peak_db);
  y.get("threshold_above_noise_db", d.threshold_above_noise_db);
  y.get("refine_iterations", d.refine_iterations);
  y.get("spectral_window", d.spectral_window);
  y.get("multipath_sigma_m", d.multipath_sigma_m);
  std::vector<std::string> problems = y.problems();
  for (const auto& v : s.validate()) problems.push_back(path + ": " + v);
  throwIfProblems("invalid scenario '" + s.name + "'", problems);
  return s;
}

std::vector<std::string> validateBaseStations(const std::vector<RadioBaseStation>& bss, const PrsConfig& prs) {
  std::vector<std::string> p;
  if (bss.empty()) p.push_back("base stations: none configured");
  for (const auto& s : til::stationProblems(bss, prs.comb_size,
                                            [&](size_t i) { return "BS" + std::to_string(bss[i].bs.id) + ": "; }))
    p.push_back(s);
  return p;
}

}  // namespace til::radio
