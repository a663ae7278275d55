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

bool parseLosMode(const std::string& s, LosMode* out) {
  for (LosMode m : {LosMode::kAlways, LosMode::kStatistical, LosMode::kGeometry})
    if (s == toString(m)) {
      *out = m;
      return true;
    }
  return false;
}

const char* toString(LosMode m) {
  return m == LosMode::kAlways ? "always" : m == LosMode::kStatistical ? "statistical" : "geometry";
}

std::vector<std::string> ClockConfig::validate() const {
  std::vector<std::string> p;
  auto check = [&](double v, const char* key, double lo, double hi, const char* unit) {
    if (!(std::isfinite(v) && v >= lo && v <= hi))
      p.push_back(std::string(key) + " = " + std::to_string(v) + ": must be in [" + std::to_string(lo) + ", " +
                  std::to_string(hi) + "] " + unit);
  };
  check(rx_offset_ns, "rx_clock_offset_ns", -1e9, 1e9, "ns");
  check(rx_drift_ppb, "rx_clock_drift_ppb", -1e6, 1e6, "ppb");
  check(rx_offset_rw_ns, "rx_clock_offset_rw_ns", 0, 1e6, "ns/sqrt(s)");
  check(rx_drift_rw_ppb, "rx_clock_drift_rw_ppb", 0, 1e6, "ppb/sqrt(s)");
  check(bs_offset_std_ns, "bs_sync_offset_std_ns", 0, 1e6, "ns");
  check(bs_jitter_ns, "bs_sync_jitter_ns", 0, 1e6, "ns");
  check(rtt_turnaround_us, "rtt_turnaround_us", 0, 1e6, "us");
  return p;
}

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
  else if (snr_db < 0.0 && !link_budget.enabled)
    p.push_back("snr_db = " + std::to_string(snr_db) + ": must be >= 0 dB (the detector thresholds assume a positive per-RE SNR)");
  const LinkBudgetConfig& lb = link_budget;
  if (!(std::isfinite(lb.tx_power_dbm) && lb.tx_power_dbm >= 0.0 && lb.tx_power_dbm <= 60.0))
    p.push_back("tx_power_dbm = " + std::to_string(lb.tx_power_dbm) + ": must be in [0, 60] dBm");
  if (!(std::isfinite(lb.bs_antenna_gain_dbi) && std::abs(lb.bs_antenna_gain_dbi) <= 40.0))
    p.push_back("bs_antenna_gain_dbi = " + std::to_string(lb.bs_antenna_gain_dbi) + ": must be in [-40, 40] dBi");
  if (!(std::isfinite(lb.ue_antenna_gain_dbi) && std::abs(lb.ue_antenna_gain_dbi) <= 40.0))
    p.push_back("ue_antenna_gain_dbi = " + std::to_string(lb.ue_antenna_gain_dbi) + ": must be in [-40, 40] dBi");
  if (!(std::isfinite(lb.noise_figure_db) && lb.noise_figure_db >= 0.0 && lb.noise_figure_db <= 30.0))
    p.push_back("noise_figure_db = " + std::to_string(lb.noise_figure_db) + ": must be in [0, 30] dB");
  if (!(lb.sf_decorrelation_los_m > 0.0) || !(lb.sf_decorrelation_nlos_m > 0.0))
    p.push_back("sf_decorrelation_los_m / sf_decorrelation_nlos_m must be > 0 m");
  if (lb.enabled && propagation == PropagationModel::kNone)
    p.push_back("link_budget: true needs a propagation model (propagation: inh_office, inf_sl, inf_dl, inf_sh, inf_dh)");
  if (los_mode == LosMode::kStatistical && propagation == PropagationModel::kNone)
    p.push_back("los_mode: statistical needs a propagation model (its LOS probability)");
  if (los_mode == LosMode::kGeometry && environment_file.empty())
    p.push_back("los_mode: geometry needs an environment file (key environment)");
  if (!(los_decorrelation_m > 0.0)) p.push_back("los_decorrelation_m must be > 0 m");
  if (!(clutter.density >= 0.0 && clutter.density < 1.0))
    p.push_back("inf_clutter_density = " + std::to_string(clutter.density) + ": must be in [0, 1)");
  if (!(clutter.size_m > 0.0)) p.push_back("inf_clutter_size_m must be > 0 m");
  if (!(clutter.height_m > 0.0)) p.push_back("inf_clutter_height_m must be > 0 m");
  if (los_mode != LosMode::kAlways)
    for (const auto& s : nlos_channel.validate()) p.push_back("nlos_channel: " + s);
  if (!(nlos_multipath_sigma_m >= 0.0 && std::isfinite(nlos_multipath_sigma_m)))
    p.push_back("nlos_multipath_sigma_m must be finite and >= 0 m");
  if (!(nlos_direct_path_loss_db >= 0.0)) p.push_back("nlos_direct_path_loss_db must be >= 0 dB");
  for (const auto& s : clocks.validate()) p.push_back(s);
  if (tdoa_reference_bs < 0) p.push_back("tdoa_reference_bs must be >= 0 (0: the first BS)");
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

namespace {
ScenarioConfig scenarioOf(const YAML::Node& root, const std::string& path);
}  // namespace

ScenarioConfig loadScenarioFile(const std::string& path) { return scenarioOf(loadYamlFile(path), path); }

ScenarioConfig loadScenario(std::istream& in, const std::string& name) { return scenarioOf(loadYaml(in, name), name); }

namespace {
ScenarioConfig scenarioOf(const YAML::Node& root, const std::string& path) {
  YamlFields y(root, path);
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
  y.get("min_path_power_db", c.min_path_power_db);
  DetectorConfig& d = s.detector;
  y.get("threshold_rel_peak_db", d.threshold_rel_peak_db);
  y.get("threshold_above_noise_db", d.threshold_above_noise_db);
  y.get("refine_iterations", d.refine_iterations);
  y.get("spectral_window", d.spectral_window);
  y.get("multipath_sigma_m", d.multipath_sigma_m);
  std::string prop = toString(s.propagation), los_mode = toString(s.los_mode), mtype = "toa", env;
  y.get("propagation", prop);
  if (!parsePropagationModel(prop, &s.propagation))
    y.problem("propagation", "'" + prop + "': must be none, inh_office, inf_sl, inf_dl, inf_sh or inf_dh");
  y.get("inf_clutter_density", s.clutter.density);
  y.get("inf_clutter_size_m", s.clutter.size_m);
  y.get("inf_clutter_height_m", s.clutter.height_m);
  LinkBudgetConfig& lb = s.link_budget;
  y.get("link_budget", lb.enabled);
  y.get("tx_power_dbm", lb.tx_power_dbm);
  y.get("bs_antenna_gain_dbi", lb.bs_antenna_gain_dbi);
  y.get("ue_antenna_gain_dbi", lb.ue_antenna_gain_dbi);
  y.get("noise_figure_db", lb.noise_figure_db);
  y.get("shadow_fading", lb.shadow_fading);
  y.get("sf_decorrelation_los_m", lb.sf_decorrelation_los_m);
  y.get("sf_decorrelation_nlos_m", lb.sf_decorrelation_nlos_m);
  y.get("los_mode", los_mode);
  if (!parseLosMode(los_mode, &s.los_mode))
    y.problem("los_mode", "'" + los_mode + "': must be always, statistical or geometry");
  y.get("los_decorrelation_m", s.los_decorrelation_m);
  y.get("environment", env);
  // NLOS parameter set: starts from the LOS one, no K-factor, clusters all NLOS.
  ChannelParams& n = s.nlos_channel;
  n = c;
  n.nlos = true;
  n.los_is_first_path = false;
  y.get("nlos_ds_mu_a", n.ds_mu_a);
  y.get("nlos_ds_mu_b", n.ds_mu_b);
  y.get("nlos_ds_freq_offset_ghz", n.ds_freq_offset_ghz);
  y.get("nlos_ds_sigma_a", n.ds_sigma_a);
  y.get("nlos_ds_sigma_b", n.ds_sigma_b);
  y.get("nlos_num_clusters", n.num_clusters);
  y.get("nlos_num_subpaths", n.num_subpaths);
  y.get("nlos_r_tau", n.r_tau);
  y.get("nlos_zeta_db", n.zeta_db);
  y.get("nlos_ds_decorrelation_m", n.ds_decorrelation_m);
  y.get("nlos_excess_delay_lg_mu", n.excess_delay_lg_mu);
  y.get("nlos_excess_delay_lg_sigma", n.excess_delay_lg_sigma);
  y.get("nlos_direct_path_loss_db", s.nlos_direct_path_loss_db);
  y.get("nlos_multipath_sigma_m", s.nlos_multipath_sigma_m);
  ClockConfig& k = s.clocks;
  y.get("rx_clock_offset_ns", k.rx_offset_ns);
  y.get("rx_clock_drift_ppb", k.rx_drift_ppb);
  y.get("rx_clock_offset_rw_ns", k.rx_offset_rw_ns);
  y.get("rx_clock_drift_rw_ppb", k.rx_drift_rw_ppb);
  y.get("bs_sync_offset_std_ns", k.bs_offset_std_ns);
  y.get("bs_sync_jitter_ns", k.bs_jitter_ns);
  y.get("rtt_turnaround_us", k.rtt_turnaround_us);
  y.get("measurement_type", mtype);
  if (!parseMeasurementType(mtype, &s.measurement_type))
    y.problem("measurement_type", "'" + mtype + "': must be toa, pseudorange, tdoa or rtt");
  y.get("tdoa_reference_bs", s.tdoa_reference_bs);
  std::vector<std::string> problems = y.problems();
  if (!env.empty()) {
    const fs::path ep = fs::path(env).is_absolute() ? fs::path(env) : fs::path(path).parent_path() / env;
    s.environment_file = ep.string();
    try {
      s.environment = loadEnvironmentFile(s.environment_file);
    } catch (const std::exception& e) {
      problems.push_back(path + ": environment '" + env + "': " + e.what());
    }
  }
  for (const auto& v : s.validate()) problems.push_back(path + ": " + v);
  throwIfProblems("invalid scenario '" + s.name + "'", problems);
  return s;
}
}  // namespace

std::vector<std::string> validateBaseStations(const std::vector<RadioBaseStation>& bss, const PrsConfig& prs) {
  std::vector<std::string> p;
  if (bss.empty()) p.push_back("base stations: none configured");
  for (const auto& s : til::stationProblems(bss, prs.comb_size,
                                            [&](size_t i) { return "BS" + std::to_string(bss[i].bs.id) + ": "; }))
    p.push_back(s);
  return p;
}

}  // namespace til::radio
