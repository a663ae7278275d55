// scripts/toa_generate as a library (toa_generate_tool.h).
#include "toa_imu_localization/experiment/toa_generate_tool.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "toa_imu_localization/eval/paper_reference.h"
#include "toa_imu_localization/eval/range_geometry.h"
#include "toa_imu_localization/eval/statistics.h"
#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/io/json_io.h"
#include "toa_imu_localization/radio/toa_generator.h"

namespace til {
namespace pipeline {

using namespace til::radio;

const char* const kToaGenerateUsage = R"(Usage: toa_generate --data DIR --scenario NAME [options]
Simulate 5G NR DL-PRS TOA ranges from a ground-truth trajectory and compare the error with the paper's Table II.
  --data DIR|FILE      ground truth: EuRoC ASL folder (groundtruth_ns.csv or mav0/...) or a TUM file
  --scenario NAME      quadriga_industrial_los | 3gpp_38901_indoor_los | mmmagic_indoor_los (config/scenarios/NAME.yaml)
  --scenario-file F    use this scenario YAML instead of --scenario
  --bs-file FILE       deployment file: the base stations [config/base_stations.yaml]
  --num-bs K           use the first K base stations of --bs-file [all]
  --mode paper|refined detector mode [paper]
  --seed N             run seed [1]; --seeds N1,N2,... runs several seeds (CSV gets a seed column, stats pool them)
  --snr-db X           override the scenario's SNR per resource element [dB]
  --no-multipath       single LOS tap (prints the Cramer-Rao bound next to the measured std)
  --out FILE.csv       measurements CSV (and FILE.stats.json) [no CSV]
  --dump-profile T     write the correlation profile of the epoch nearest to T seconds after the start
  --profile-bs ID      BS of the profile dump [1]
  --profile-out F      profile CSV [profile.csv]
  --los-mode M         override the scenario's los_mode: always | statistical | geometry
  --measurement-type T override the scenario's measurement_type: toa | pseudorange | tdoa | rtt
  --figures DIR        write DIR/ranges.csv (unless --out), track.csv, stations.csv and figures.json, the data of the
                       PNG figures that scripts/toa_generate then draws with tools/plot_radio.py
                       (room with BSs, obstacles and the track coloured by the number of LOS links; range-error
                       histograms LOS vs NLOS; SNR over time per BS)
  --help               this text
Besides the per-BS error table it prints (and writes under "geometry" in FILE.stats.json) the DOP at the track's
centroid and, per seed, the position offset that each BS's mean error causes in a least-squares range fix there:
what a constant error per BS does to the height in a near-planar deployment (toa and rtt only).
CSV columns: seed,t_s,bs_id,range_m,true_range_m,error_m,sigma_m,detected,first_is_strongest,peak_index,quality,
  then type,ref_bs_id,los,blocking_obstacles,snr_db,path_snr_db,rsrp_dbm,path_loss_db,first_path_excess_m,
  toa_range_m,rx_clock_offset_ns,bs_clock_offset_ns (docs/radio.md "Measurement reports")
)";

ToaGenerateArgs parseToaGenerateArgs(int argc, const char* const* argv) {
  ToaGenerateArgs a;
  auto need = [&](int& i) -> std::string {
    if (i + 1 >= argc) throw ConfigError(std::string(argv[i]) + ": missing value");
    return argv[++i];
  };
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    if (s == "--help" || s == "-h") {
      a.help = true;
      return a;
    }
    else if (s == "--data") a.data = need(i);
    else if (s == "--scenario") a.scenario = need(i);
    else if (s == "--scenario-file") a.scenario_file = need(i);
    else if (s == "--bs-file") a.bs_file = need(i);
    else if (s == "--num-bs") a.num_bs = std::stoi(need(i));
    else if (s == "--mode") a.mode = need(i);
    else if (s == "--seed") a.seeds = {std::stoull(need(i))};
    else if (s == "--seeds") {
      a.seeds.clear();
      std::stringstream ss(need(i));
      std::string t;
      while (std::getline(ss, t, ',')) a.seeds.push_back(std::stoull(t));
    }
    else if (s == "--snr-db") a.snr_db = std::stod(need(i)), a.snr_set = true;
    else if (s == "--no-multipath") a.no_multipath = true;
    else if (s == "--out") a.out = need(i);
    else if (s == "--dump-profile") a.dump_t = std::stod(need(i));
    else if (s == "--profile-bs") a.profile_bs = std::stoi(need(i));
    else if (s == "--profile-out") a.profile_out = need(i);
    else if (s == "--los-mode") a.los_mode = need(i);
    else if (s == "--measurement-type") a.mtype = need(i);
    else if (s == "--figures") a.figures = need(i);
    else throw ConfigError("unknown option '" + s + "' (see --help)");
  }
  if (a.data.empty()) throw ConfigError("--data: required (see --help)");
  if (a.scenario.empty() && a.scenario_file.empty()) throw ConfigError("--scenario: required (see --help)");
  if (a.seeds.empty()) throw ConfigError("--seeds: empty list");
  return a;
}

namespace {

const char* kCsvHeader =
    "seed,t_s,bs_id,range_m,true_range_m,error_m,sigma_m,detected,first_is_strongest,peak_index,quality,"
    "type,ref_bs_id,los,blocking_obstacles,snr_db,path_snr_db,rsrp_dbm,path_loss_db,first_path_excess_m,"
    "toa_range_m,rx_clock_offset_ns,bs_clock_offset_ns\n";

struct Acc {
  double s = 0, s2 = 0;
  long n = 0, missed = 0;
  void add(double e) { s += e, s2 += e * e, ++n; }
  double mean() const { return n ? s / n : NAN; }
  double std() const { return n > 1 ? std::sqrt(std::max(0.0, (s2 - s * s / n) / (n - 1))) : NAN; }
};

// Errors of one BS in one LOS state: mean, std, 95th percentile of |error|, mean reported sigma.
struct StateAcc {
  Acc err;
  std::vector<double> abs_err;
  double sigma_sum = 0;
  long epochs = 0;  // epochs in this state, detected or not
  void add(double e, double sigma) { err.add(e), abs_err.push_back(std::abs(e)), sigma_sum += sigma; }
  double p95() const {
    if (abs_err.empty()) return NAN;
    std::vector<double> v(abs_err);
    std::sort(v.begin(), v.end());
    return eval::nearestRank(v, 0.95);
  }
  double meanSigma() const { return err.n ? sigma_sum / err.n : NAN; }
  Json json() const {
    return Json{{"epochs", epochs}, {"n", err.n}, {"missed", err.missed}, {"mean_m", jsonNumber(err.mean())},
                {"std_m", jsonNumber(err.std())}, {"p95_abs_m", jsonNumber(p95())},
                {"mean_sigma_m", jsonNumber(meanSigma())}};
  }
};

// The statistics of every seed's ranges.
struct Generated {
  std::map<int, Acc> acc;
  std::map<int, StateAcc> acc_los, acc_nlos;
  std::map<int, std::vector<double>> per_seed_std;
  double elapsed_s = 0.0, crlb_m = 0.0;
  // Geometry: what each seed's constant part of the errors (mean per BS) does to a range fix at the track's centroid.
  Vec3 centroid = Vec3::Zero();
  Json geometry_seeds = Json::array();
  std::optional<eval::RangeGeometry> geometry_dop;
};

// --figures DIR: the track and the stations beside the ranges, for tools/plot_radio.py.
void writeFigureInputs(const std::string& dir, const std::vector<ReceiverState>& track, const ToaGeneratorConfig& cfg) {
  std::filesystem::create_directories(dir);
  std::ofstream tr(dir + "/track.csv"), st(dir + "/stations.csv");
  if (!tr || !st) throw ConfigError("--figures " + dir + ": cannot write");
  tr << "t_s,x_m,y_m,z_m\n";
  char line[160];
  for (const auto& s : track) {  // t_s with the CSV's "%.6f", so that the plot can join the two files on it
    std::snprintf(line, sizeof line, "%.6f,%.6f,%.6f,%.6f\n", s.t_s, s.p_rx_in_world.x(), s.p_rx_in_world.y(), s.p_rx_in_world.z());
    tr << line;
  }
  st << "bs_id,x_m,y_m,z_m\n";
  for (const auto& b : cfg.base_stations) st << b.bs.id << "," << b.bs.p_in_world.x() << "," << b.bs.p_in_world.y() << "," << b.bs.p_in_world.z() << "\n";
}

// One CSV row of a report.
void writeRow(std::ostream& csv, std::uint64_t seed, double t_s, const ToaDiagnostics& d) {
  const auto& m = d.meas;
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "%llu,%.6f,%d,%.6f,%.6f,%.6f,%.6f,%d,%d,%d,%.4f,%s,%d,%d,%d,%.3f,%.3f,%.3f,%.3f,%.6f,%.6f,%.4f,%.4f\n",
                static_cast<unsigned long long>(seed), t_s, m.bs_id, m.range_m, m.true_range_m, m.range_m - m.true_range_m,
                m.sigma_m, m.detected ? 1 : 0, d.detection.first_is_strongest ? 1 : 0, d.detection.peak_index, m.quality,
                measurementTypeName(m.type), m.ref_bs_id, d.los ? 1 : 0, d.blocking_obstacles, d.snr_db, d.path_snr_db,
                d.rsrp_dbm, d.path_loss_db, d.first_path_excess_m, d.toa_range_m, d.rx_clock_offset_ns,
                d.bs_clock_offset_ns);
  csv << buf;
}

// --dump-profile: the correlation profile of a.profile_bs at the epoch nearest to a.dump_t after the start.
void dumpProfile(const ToaGenerateArgs& a, const ToaGeneratorConfig& cfg, ToaGenerator& gen,
                 const std::vector<ReceiverState>& track) {
  const ReceiverState* best = &track.front();
  for (const auto& s : track)
    if (std::abs(s.t_s - track.front().t_s - a.dump_t) < std::abs(best->t_s - track.front().t_s - a.dump_t)) best = &s;
  size_t bi = cfg.base_stations.size();
  for (size_t b = 0; b < cfg.base_stations.size(); ++b)
    if (cfg.base_stations[b].bs.id == a.profile_bs) bi = b;
  if (bi == cfg.base_stations.size()) throw ConfigError("--profile-bs " + std::to_string(a.profile_bs) + ": not among the BSs used");
  const auto d = gen.generateOne(bi, best->t_s, best->p_rx_in_world, best->v_rx_in_world, true);
  std::ofstream pf(a.profile_out);
  if (!pf) throw ConfigError("--profile-out " + a.profile_out + ": cannot write");
  const double dx = cfg.scenario.prs.sampleSpacingM();
  pf.precision(12);
  pf << "# t_s=" << best->t_s << " bs_id=" << a.profile_bs << " true_range_m=" << d.meas.true_range_m
     << " detected_range_m=" << d.meas.range_m << " threshold=" << d.detection.threshold << "\n";
  pf << "delay_m,magnitude,threshold,detected_peak_m,true_delay_m\n";
  for (int i = 0; i <= 2 * cfg.scenario.prs.cpSamples() && i < cfg.scenario.prs.fft_size; ++i)
    pf << i * dx << "," << std::abs(d.profile[i]) << "," << d.detection.threshold << "," << d.meas.range_m << ","
       << d.meas.true_range_m << "\n";
  std::cerr << "toa_generate: wrote profile of BS" << a.profile_bs << " at t = " << best->t_s << " s to " << a.profile_out << "\n";
}

// Every seed's ranges along the track: into csv (when open) and the statistics.
Generated generate(const ToaGenerateArgs& a, ToaGeneratorConfig cfg, const std::vector<ReceiverState>& track,
                   std::ofstream& csv) {
  Generated g;
  for (const auto& s : track) g.centroid += s.p_rx_in_world / double(track.size());
  for (std::uint64_t seed : a.seeds) {
    cfg.seed = seed;
    ToaGenerator gen(cfg);  // validates everything (throws listing all problems)
    throwIfProblems("receiver track incompatible with the configuration", gen.checkTrack(track));
    g.crlb_m = gen.crlbRangeStdM();
    std::map<int, Acc> seed_acc;
    std::map<int, double> seed_sigma_sum;
    const auto t0 = std::chrono::steady_clock::now();
    for (const auto& s : track) {
      for (const auto& d : gen.generateReports(s.t_s, s.p_rx_in_world, s.v_rx_in_world)) {
        const auto& m = d.meas;
        StateAcc& sa = d.los ? g.acc_los[m.bs_id] : g.acc_nlos[m.bs_id];
        ++sa.epochs;
        if (m.detected) {
          g.acc[m.bs_id].add(m.range_m - m.true_range_m), seed_acc[m.bs_id].add(m.range_m - m.true_range_m);
          seed_sigma_sum[m.bs_id] += m.sigma_m;
          sa.add(m.range_m - m.true_range_m, m.sigma_m);
        } else {
          ++g.acc[m.bs_id].missed;
          ++sa.err.missed;
        }
        if (csv.is_open()) writeRow(csv, seed, s.t_s, d);
      }
    }
    g.elapsed_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (auto& kv : seed_acc) g.per_seed_std[kv.first].push_back(kv.second.std());
    if (cfg.scenario.measurement_type == MeasurementType::kToa || cfg.scenario.measurement_type == MeasurementType::kRtt) {
      std::vector<Vec3> st;
      std::vector<double> mean_err, mean_sigma;
      for (const auto& b : cfg.base_stations) {
        const auto it = seed_acc.find(b.bs.id);
        if (it == seed_acc.end() || it->second.n == 0) continue;
        st.push_back(b.bs.p_in_world);
        mean_err.push_back(it->second.mean());
        mean_sigma.push_back(seed_sigma_sum[b.bs.id] / it->second.n);
      }
      if (const auto r = eval::rangeGeometry(g.centroid, st, mean_err, mean_sigma)) {
        g.geometry_seeds.push_back(Json{{"seed", seed}, {"mean_error_offset_m", {r->offset_m.x(), r->offset_m.y(), r->offset_m.z()}}});
        if (!g.geometry_dop) g.geometry_dop = eval::rangeGeometry(g.centroid, st, std::vector<double>(st.size(), 0.0));
      }
    }
    if (!std::isnan(a.dump_t) && seed == a.seeds.front()) dumpProfile(a, cfg, gen, track);
  }
  return g;
}

// The tables on stdout: per BS against the paper's Table II, LOS / NLOS (realistic scenarios), the geometry.
void printReport(const ToaGenerateArgs& a, const ToaGeneratorConfig& cfg, const Generated& g, size_t epochs,
                 const std::string& gt_path) {
  eval::paper::TableIIRow t2;  // the paper's values beside ours
  const bool has_t2 = eval::paper::tableII(cfg.scenario.name, &t2);
  std::printf("toa_generate: scenario %s, mode %s, %s, SNR %.1f dB/RE, %zu epochs x %d BSs x %zu seeds (%s), %.2f s\n",
              cfg.scenario.name.c_str(), toString(cfg.mode), cfg.scenario.channel.multipath ? "multipath" : "LOS only",
              cfg.scenario.snr_db, epochs, int(cfg.base_stations.size()), a.seeds.size(), gt_path.c_str(), g.elapsed_s);
  std::printf("%-6s %10s %10s %14s %10s %10s %8s\n", "BS", "mean[m]", "std[m]", "std/seed min-max", "paper_mean", "paper_std", "missed");
  for (const auto& kv : g.acc) {
    const int id = kv.first;
    double lo = 1e9, hi = 0;
    const auto ps = g.per_seed_std.find(id);  // none: every range of this BS was missed
    if (ps != g.per_seed_std.end())
      for (double s : ps->second) lo = std::min(lo, s), hi = std::max(hi, s);
    const bool have = has_t2 && id >= 1 && id <= 5;
    std::printf("TOA#%-2d %10.4f %10.4f %6.3f-%-7.3f %10s %10s %8ld\n", id, kv.second.mean(), kv.second.std(), lo, hi,
                have ? std::to_string(t2.mean_m[id - 1]).substr(0, 7).c_str() : "-",
                have ? std::to_string(t2.std_m[id - 1]).substr(0, 6).c_str() : "-", kv.second.missed);
  }
  if (cfg.scenario.realistic()) {
    std::printf("%s, los_mode %s, link budget %s, type %s\n", cfg.scenario.name.c_str(),
                toString(cfg.scenario.los_mode), cfg.scenario.link_budget.enabled ? "on" : "off",
                measurementTypeName(cfg.scenario.measurement_type));
    std::printf("%-6s %6s | %8s %8s %8s %8s %8s %6s | %8s %8s %8s %6s\n", "BS", "LOS%", "LOS mean", "std", "p95|e|",
                "sigma", "sig/std", "missed", "NLOSmean", "std", "p95|e|", "missed");
    const StateAcc none;
    const auto of = [&](const std::map<int, StateAcc>& m, int id) -> const StateAcc& {
      const auto it = m.find(id);
      return it == m.end() ? none : it->second;
    };
    for (const auto& kv : g.acc) {
      const int id = kv.first;
      const StateAcc &l = of(g.acc_los, id), &n = of(g.acc_nlos, id);
      const double frac = 100.0 * l.epochs / std::max<long>(1, l.epochs + n.epochs);
      std::printf("BS%-4d %6.1f | %8.4f %8.4f %8.4f %8.4f %8.2f %6ld | %8.4f %8.4f %8.4f %6ld\n", id, frac,
                  l.err.mean(), l.err.std(), l.p95(), l.meanSigma(), l.meanSigma() / l.err.std(), l.err.missed,
                  n.err.mean(), n.err.std(), n.p95(), n.err.missed);
    }
    // All BSs pooled.
    StateAcc pl, pn;
    for (auto* pair : {&g.acc_los, &g.acc_nlos})
      for (const auto& kv : *pair) {
        StateAcc& dst = pair == &g.acc_los ? pl : pn;
        dst.epochs += kv.second.epochs;
        dst.err.s += kv.second.err.s, dst.err.s2 += kv.second.err.s2, dst.err.n += kv.second.err.n;
        dst.err.missed += kv.second.err.missed;
        dst.sigma_sum += kv.second.sigma_sum;
        dst.abs_err.insert(dst.abs_err.end(), kv.second.abs_err.begin(), kv.second.abs_err.end());
      }
    std::printf("%-6s %6.1f | %8.4f %8.4f %8.4f %8.4f %8.2f %6ld | %8.4f %8.4f %8.4f %6ld\n", "all",
                100.0 * pl.epochs / std::max<long>(1, pl.epochs + pn.epochs), pl.err.mean(), pl.err.std(), pl.p95(),
                pl.meanSigma(), pl.meanSigma() / pl.err.std(), pl.err.missed, pn.err.mean(), pn.err.std(), pn.p95(),
                pn.err.missed);
  }
  if (g.geometry_dop) {
    std::printf("geometry at the track's centroid (%.2f, %.2f, %.2f) m: DOP x %.2f y %.2f z %.2f; position offset of a\n"
                "  fix from each seed's mean error per BS (weighted least squares, eval/range_geometry.h):\n",
                g.centroid.x(), g.centroid.y(), g.centroid.z(), g.geometry_dop->dop.x(), g.geometry_dop->dop.y(),
                g.geometry_dop->dop.z());
    for (const auto& s : g.geometry_seeds)
      std::printf("  seed %-4llu dx %7.3f  dy %7.3f  dz %7.3f m\n", static_cast<unsigned long long>(s["seed"].get<std::uint64_t>()),
                  s["mean_error_offset_m"][0].get<double>(), s["mean_error_offset_m"][1].get<double>(),
                  s["mean_error_offset_m"][2].get<double>());
  }
  const double dx = cfg.scenario.prs.sampleSpacingM();
  std::printf("sample spacing %.4f m (sample/sqrt(12) = %.4f m); CRLB (LOS, %.1f dB/RE, %d REs) = %.5f m\n", dx,
              dx / std::sqrt(12.0), cfg.scenario.snr_db, cfg.scenario.prs.numSubcarriers(), g.crlb_m);
}

// FILE.stats.json beside the ranges' CSV FILE.csv.
void writeStats(const std::string& out_csv, const ToaGenerateArgs& a, const ToaGeneratorConfig& cfg, const Generated& g,
                size_t epochs) {
  eval::paper::TableIIRow t2;
  const bool has_t2 = eval::paper::tableII(cfg.scenario.name, &t2);
  const std::string jpath = (out_csv.size() > 4 && out_csv.substr(out_csv.size() - 4) == ".csv" ? out_csv.substr(0, out_csv.size() - 4) : out_csv) + ".stats.json";
  const double dx = cfg.scenario.prs.sampleSpacingM();
  Json js;
  js["scenario"] = cfg.scenario.name;
  js["mode"] = toString(cfg.mode);
  js["multipath"] = cfg.scenario.channel.multipath;
  js["snr_db"] = jsonNumber(cfg.scenario.snr_db);
  js["seeds"] = a.seeds;
  js["epochs"] = epochs;
  js["sample_spacing_m"] = jsonNumber(dx);
  if (!cfg.scenario.channel.multipath) js["crlb_std_m"] = jsonNumber(g.crlb_m);
  js["per_bs"] = Json::array();
  const StateAcc none;
  for (const auto& kv : g.acc) {
    const int id = kv.first;
    Json b{{"bs_id", id}, {"mean_m", jsonNumber(kv.second.mean())}, {"std_m", jsonNumber(kv.second.std())},
           {"n", kv.second.n}, {"missed", kv.second.missed}};
    if (has_t2 && id >= 1 && id <= 5) {
      b["paper_mean_m"] = t2.mean_m[id - 1];
      b["paper_std_m"] = t2.std_m[id - 1];
    }
    b["los"] = (g.acc_los.count(id) ? g.acc_los.at(id) : none).json();
    b["nlos"] = (g.acc_nlos.count(id) ? g.acc_nlos.at(id) : none).json();
    js["per_bs"].push_back(b);
  }
  if (g.geometry_dop)
    js["geometry"] = Json{{"point_m", {g.centroid.x(), g.centroid.y(), g.centroid.z()}},
                          {"dop", {g.geometry_dop->dop.x(), g.geometry_dop->dop.y(), g.geometry_dop->dop.z()}},
                          {"per_seed", g.geometry_seeds}};
  js["los_mode"] = toString(cfg.scenario.los_mode);
  js["link_budget"] = cfg.scenario.link_budget.enabled;
  js["measurement_type"] = measurementTypeName(cfg.scenario.measurement_type);
  writeJsonFile(jpath, js);
  std::fprintf(stderr, "toa_generate: wrote %s and %s\n", out_csv.c_str(), jpath.c_str());
}

}  // namespace

void runToaGenerate(const ToaGenerateArgs& a, const std::string& scenario_dir) {
  ToaGeneratorConfig cfg;
  cfg.scenario = a.scenario_file.empty() ? loadScenario(scenario_dir, a.scenario) : loadScenarioFile(a.scenario_file);
  if (a.no_multipath) cfg.scenario.channel.multipath = false;
  if (a.snr_set) cfg.scenario.snr_db = a.snr_db;  // NaN is passed on and rejected by validate()
  if (!a.los_mode.empty() && !parseLosMode(a.los_mode, &cfg.scenario.los_mode))
    throw ConfigError("--los-mode '" + a.los_mode + "': must be always, statistical or geometry");
  if (!a.mtype.empty() && !parseMeasurementType(a.mtype, &cfg.scenario.measurement_type))
    throw ConfigError("--measurement-type '" + a.mtype + "': must be toa, pseudorange, tdoa or rtt");
  cfg.mode = parseDetectionMode(a.mode);
  cfg.base_stations = loadStations(a.bs_file.empty() ? TIL_DEFAULT_BS_FILE : a.bs_file, a.num_bs);
  std::string gt_path;
  const Trajectory gt = loadGroundTruth(a.data, &gt_path);
  const auto track = sampleTrajectory(gt, cfg.epoch_rate_hz, cfg.antenna_in_body);
  std::string out_csv = a.out;
  if (!a.figures.empty()) {
    writeFigureInputs(a.figures, track, cfg);
    if (out_csv.empty()) out_csv = a.figures + "/ranges.csv";
  }
  std::ofstream csv;
  if (!out_csv.empty()) {
    csv.open(out_csv);
    if (!csv) throw ConfigError("--out " + out_csv + ": cannot write");
    csv << kCsvHeader;
  }
  const Generated g = generate(a, cfg, track, csv);
  printReport(a, cfg, g, track.size(), gt_path);
  if (!out_csv.empty()) writeStats(out_csv, a, cfg, g, track.size());
  if (!a.figures.empty())
    // What tools/plot_radio.py needs beside the CSV files: the ranges' file, the scene and the title.
    writeJsonFile(a.figures + "/figures.json", Json{{"ranges", std::filesystem::absolute(out_csv).string()},
                                                    {"environment", cfg.scenario.environment_file},
                                                    {"title", cfg.scenario.name}});
}

}  // namespace pipeline
}  // namespace til
