// scripts/consistency as a library (consistency_tool.h).
#include "toa_imu_localization/experiment/consistency_tool.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>

#include "toa_imu_localization/experiment/consistency.h"
#include "toa_imu_localization/io/json_io.h"

namespace til {
namespace pipeline {

const char* const kConsistencyUsage = R"(Usage: scripts/consistency --out DIR [--seeds N] [--duration S] [--range-sigma S] [--bs-file FILE]
                          [--num-bs K] [--stride M] [--set KEY=VALUE ...] [--no-plot]

For seeds 1..N (default 20) a synthetic flight of S seconds (default 30; the seed selects the flight and its IMU
noise) with Gaussian ranges (default sigma 0.18 m, the same seed) to the first K base stations of --bs-file
(default all of config/base_stations.yaml), run through the graph estimator's offline path with its default
parameters. Measured per seed and pooled:
  online   NEES of the newest node's position after each update (its marginal covariance: the odometry's)
  smoothed NEES of every M-th node (default every node) after the final refinement
  PCRB     the same graph's information matrix at the true trajectory; sqrt(mean trace) vs the smoothed ATE
Writes DIR/consistency.json, DIR/consistency.md (table), DIR/nees_over_time.csv (per node, means over seeds: NEES,
squared errors, PCRB trace); scripts/consistency then draws DIR/consistency.png (NEES over time pooled over seeds
with the chi-square 95 % band; tools/plot_consistency.py, needs /usr/bin/python3 with matplotlib; --no-plot skips it).
--set KEY=VALUE (repeatable) overrides an estimator parameter for a what-if (the keys of EstimatorParams, as in
config/estimator.yaml, e.g. --set prior_bias_acc_sigma=0.05); the command in the outputs lists them.
)";

namespace {

Json intervalJson(const pipeline::Interval& i) { return Json::array({i.lo, i.hi}); }

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

}  // namespace

ConsistencyToolArgs parseConsistencyToolArgs(int argc, const char* const* argv, const std::string& default_bs_file) {
  ConsistencyToolArgs a;
  a.bs_file = default_bs_file;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError(f + " needs a value");
      return argv[++i];
    };
    if (f == "-h" || f == "--help") {
      a.help = true;
      return a;
    } else if (f == "--out") a.out = val();
    else if (f == "--seeds") a.seeds = std::atoi(val().c_str());
    else if (f == "--duration") a.duration = std::atof(val().c_str());
    else if (f == "--range-sigma") a.sigma = std::atof(val().c_str());
    else if (f == "--bs-file") a.bs_file = val();
    else if (f == "--num-bs") a.num_bs = std::atoi(val().c_str());
    else if (f == "--stride") a.stride = std::atoi(val().c_str());
    else if (f == "--no-plot") continue;  // scripts/consistency's: the tool itself draws nothing
    else if (f == "--set") {
      const std::string kv = val();
      const auto eq = kv.find('=');
      if (eq == std::string::npos || eq == 0) throw UsageError("--set needs KEY=VALUE, got '" + kv + "'");
      a.sets.emplace_back(kv.substr(0, eq), kv.substr(eq + 1));
    } else {
      throw UsageError("unknown option '" + f + "' (see --help)");
    }
  }
  if (a.out.empty() || a.seeds < 1 || !(a.duration >= 2) || !(a.sigma > 0) || a.num_bs < 0 || a.stride < 1)
    throw UsageError("need --out DIR, --seeds >= 1, --duration >= 2, --range-sigma > 0, --stride >= 1 (see --help)");
  return a;
}

int runConsistencyTool(const ConsistencyToolArgs& a) {
  ConsistencyOptions opt;
  try {
    opt.stations = loadStations(a.bs_file, a.num_bs);
    for (const auto& kv : a.sets) opt.estimator.table().set(kv.first, kv.second);
  } catch (const std::exception& e) {
    throw UsageError(e.what());
  }
  opt.duration_s = a.duration;
  opt.range_sigma_m = a.sigma;
  opt.node_stride = a.stride;

  const auto t_start = std::chrono::steady_clock::now();
  std::vector<SeedConsistency> runs;
  for (int s = 1; s <= a.seeds; ++s) {
    try {
      runs.push_back(runConsistencySeed(std::uint64_t(s), opt));
    } catch (const std::exception& e) {
      std::cerr << "consistency: seed " << s << ": " << e.what() << "\n";
      return 1;
    }
    const auto& r = runs.back();
    std::printf("seed %2d: NEES smoothed %.3f online %.3f, ATE %.4f m, sqrt(PCRB) %.4f m, ratio %.3f; height: RMSE %.4f m, "
                "sqrt(PCRB) %.4f m\n", s, r.mean_nees_smoothed, r.mean_nees_online, r.ate_smoothed_m, r.sqrt_pcrb_m,
                r.ate_smoothed_m / r.sqrt_pcrb_m, r.rmse_z_smoothed_m, r.sqrt_pcrb_z_m);
  }
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();

  // Pooled over seeds and nodes (every sample weighs the same).
  struct Pool {
    double nees = 0, err2 = 0, trace = 0, pcrb = 0, err2_z = 0, pcrb_z = 0;
    size_t n = 0;
  } ps, po;
  for (const auto& r : runs) {
    for (const auto& x : r.smoothed) ps.nees += x.nees, ps.err2 += x.err2_m2, ps.trace += x.trace_m2, ps.pcrb += x.pcrb_trace_m2,
          ps.err2_z += x.err_z_m2, ps.pcrb_z += x.pcrb_z_m2, ++ps.n;
    for (const auto& x : r.online) po.nees += x.nees, po.err2 += x.err2_m2, po.trace += x.trace_m2, ++po.n;
  }
  std::map<std::string, std::pair<double, double>> chi2;
  for (const auto& r : runs)
    for (const auto& kv : r.truth_chi2) chi2[kv.first].first += kv.second.first, chi2[kv.first].second += kv.second.second;
  const double nees_s = ps.nees / ps.n, nees_o = po.nees / po.n;
  const double ate_s = std::sqrt(ps.err2 / ps.n), ate_o = std::sqrt(po.err2 / po.n);
  const double sqrt_pcrb = std::sqrt(ps.pcrb / ps.n);
  const double rmse_z = std::sqrt(ps.err2_z / ps.n), sqrt_pcrb_z = std::sqrt(ps.pcrb_z / ps.n);
  const double sig_s = std::sqrt(ps.trace / ps.n), sig_o = std::sqrt(po.trace / po.n);
  const auto band_s = neesAverageInterval(ps.n, 3, 0.95), band_o = neesAverageInterval(po.n, 3, 0.95);
  // Seeds are the independent draws; nodes within one seed are correlated. The band of the mean over seeds of
  // each seed's average, if each seed gave only one chi2(3) sample's worth of information (fully correlated
  // nodes), is the widest the pooled average can honestly be held to.
  const auto band_seeds = neesAverageInterval(runs.size(), 3, 0.95);
  const auto band_1 = neesAverageInterval(1, 3, 0.95);

  std::printf("whitened residual at truth, chi2 / dof:");
  for (const auto& kv : chi2) std::printf(" %s %.3f", kv.first.c_str(), kv.second.first / kv.second.second);
  std::printf("\n");
  std::printf("pooled (%zu seeds, %zu smoothed / %zu online samples, %.1f s):\n", runs.size(), ps.n, po.n, elapsed);
  std::printf("  NEES smoothed %.3f (target [1.5, 6]; chi2 95%% of %zu samples [%.3f, %.3f])\n", nees_s, ps.n, band_s.lo, band_s.hi);
  std::printf("  NEES online   %.3f (chi2 95%% of %zu samples [%.3f, %.3f])\n", nees_o, po.n, band_o.lo, band_o.hi);
  std::printf("  ATE smoothed %.4f m, sqrt(PCRB) %.4f m, ratio %.3f (target <= 1.2); ATE online %.4f m\n", ate_s, sqrt_pcrb,
              ate_s / sqrt_pcrb, ate_o);
  std::printf("  height: RMSE smoothed %.4f m, sqrt(PCRB) %.4f m\n", rmse_z, sqrt_pcrb_z);

  namespace fs = std::filesystem;
  try {
    fs::create_directories(a.out);
    Json j;
    j["command"] = "scripts/consistency --seeds " + std::to_string(a.seeds) + " --duration " + fmt("%g", a.duration) +
                   " --range-sigma " + fmt("%g", a.sigma) + " --stride " + std::to_string(a.stride);
    for (const auto& kv : a.sets) j["command"] = j["command"].get<std::string>() + " --set " + kv.first + "=" + kv.second;
    j["bs_file"] = a.bs_file;
    j["num_bs"] = opt.stations.size();
    j["duration_s"] = a.duration;
    j["range_sigma_m"] = a.sigma;
    j["node_stride"] = a.stride;
    j["elapsed_s"] = elapsed;
    j["pooled"] = {{"seeds", runs.size()},
                   {"smoothed_samples", ps.n},
                   {"online_samples", po.n},
                   {"nees_smoothed", nees_s},
                   {"nees_online", nees_o},
                   {"nees_smoothed_chi2_95", intervalJson(band_s)},
                   {"nees_online_chi2_95", intervalJson(band_o)},
                   {"nees_seed_average_chi2_95_if_nodes_fully_correlated", intervalJson(band_seeds)},
                   {"ate_smoothed_m", ate_s},
                   {"ate_online_m", ate_o},
                   {"sqrt_pcrb_m", sqrt_pcrb},
                   {"ate_over_sqrt_pcrb", ate_s / sqrt_pcrb},
                   {"rmse_z_smoothed_m", rmse_z},
                   {"sqrt_pcrb_z_m", sqrt_pcrb_z},
                   {"sqrt_trace_smoothed_m", sig_s},
                   {"sqrt_trace_online_m", sig_o}};
    j["whitened_residual_at_truth"] = Json::object();
    for (const auto& kv : chi2)
      j["whitened_residual_at_truth"][kv.first] = {{"chi2_over_dof", kv.second.first / kv.second.second},
                                                   {"dof", kv.second.second}};
    j["seeds"] = Json::array();
    for (const auto& r : runs)
      j["seeds"].push_back({{"seed", r.seed},
                            {"nodes", r.num_nodes},
                            {"nees_smoothed", r.mean_nees_smoothed},
                            {"nees_online", r.mean_nees_online},
                            {"ate_smoothed_m", r.ate_smoothed_m},
                            {"ate_online_m", r.ate_online_m},
                            {"sqrt_pcrb_m", r.sqrt_pcrb_m},
                            {"ate_over_sqrt_pcrb", r.ate_smoothed_m / r.sqrt_pcrb_m},
                            {"rmse_z_smoothed_m", r.rmse_z_smoothed_m},
                            {"sqrt_pcrb_z_m", r.sqrt_pcrb_z_m},
                            {"sqrt_trace_smoothed_m", r.sqrt_trace_smoothed_m},
                            {"sqrt_trace_online_m", r.sqrt_trace_online_m}});
    writeJsonFile(a.out + "/consistency.json", j);

    // NEES over time, pooled over seeds: per node index, the average over seeds (seeds share the node grid).
    std::map<size_t, std::pair<double, int>> on, sm;
    std::map<size_t, double> tt, e2s, pc, e2o;
    for (const auto& r : runs) {
      for (const auto& x : r.online) on[x.node].first += x.nees, ++on[x.node].second, tt[x.node] = x.t_s, e2o[x.node] += x.err2_m2;
      for (const auto& x : r.smoothed)
        sm[x.node].first += x.nees, ++sm[x.node].second, tt[x.node] = x.t_s, e2s[x.node] += x.err2_m2, pc[x.node] += x.pcrb_trace_m2;
    }
    {
      std::ofstream f(a.out + "/nees_over_time.csv");
      f << "node,t_s,seeds,nees_online,nees_smoothed,chi2_lo,chi2_hi,err2_online_m2,err2_smoothed_m2,pcrb_trace_m2\n";
      for (const auto& kv : tt) {
        const size_t k = kv.first;
        const int m = std::max(on.count(k) ? on[k].second : 0, sm.count(k) ? sm[k].second : 0);
        const auto b = neesAverageInterval(size_t(m), 3, 0.95);
        f << k << "," << kv.second << "," << m << ",";
        if (on.count(k)) f << on[k].first / on[k].second;
        f << ",";
        if (sm.count(k)) f << sm[k].first / sm[k].second;
        f << "," << b.lo << "," << b.hi << ",";
        if (on.count(k)) f << e2o[k] / on[k].second;
        f << ",";
        if (sm.count(k)) f << e2s[k] / sm[k].second << "," << pc[k] / sm[k].second;
        else f << ",";
        f << "\n";
      }
    }

    std::ostringstream md;
    md << "# Covariance consistency\n\n`" << j["command"].get<std::string>() << " --out DIR`: " << runs.size()
       << " seeds, " << fmt("%g", a.duration) << " s synthetic flights, " << opt.stations.size()
       << " BSs, Gaussian ranges sigma " << fmt("%g", a.sigma) << " m, default estimator parameters. NEES of the "
       << "3D position (target average 3; 95 % band of a single chi2(3) sample: [" << fmt("%.3f", band_1.lo) << ", "
       << fmt("%.3f", band_1.hi) << "]).\n\n";
    md << "| seed | NEES smoothed | NEES online | ATE smoothed [m] | sqrt(PCRB) [m] | ATE / sqrt(PCRB) | ATE online [m] | "
          "sqrt(tr P) online [m] |\n|---|---|---|---|---|---|---|---|\n";
    for (const auto& r : runs)
      md << "| " << r.seed << " | " << fmt("%.3f", r.mean_nees_smoothed) << " | " << fmt("%.3f", r.mean_nees_online) << " | "
         << fmt("%.4f", r.ate_smoothed_m) << " | " << fmt("%.4f", r.sqrt_pcrb_m) << " | "
         << fmt("%.3f", r.ate_smoothed_m / r.sqrt_pcrb_m) << " | " << fmt("%.4f", r.ate_online_m) << " | "
         << fmt("%.4f", r.sqrt_trace_online_m) << " |\n";
    md << "| **pooled** | **" << fmt("%.3f", nees_s) << "** | **" << fmt("%.3f", nees_o) << "** | **" << fmt("%.4f", ate_s)
       << "** | **" << fmt("%.4f", sqrt_pcrb) << "** | **" << fmt("%.3f", ate_s / sqrt_pcrb) << "** | **" << fmt("%.4f", ate_o)
       << "** | **" << fmt("%.4f", sig_o) << "** |\n\n";
    md << "- chi-square 95 % interval of the pooled average of " << ps.n << " independent 3-dof NEES samples: ["
       << fmt("%.3f", band_s.lo) << ", " << fmt("%.3f", band_s.hi) << "] (smoothed), of " << po.n << ": ["
       << fmt("%.3f", band_o.lo) << ", " << fmt("%.3f", band_o.hi) << "] (online). Neighbouring nodes' errors are "
       << "strongly correlated, so this is tighter than the real spread; with one independent sample per seed the "
       << "interval is [" << fmt("%.3f", band_seeds.lo) << ", " << fmt("%.3f", band_seeds.hi) << "].\n";
    md << "- sqrt(mean trace P): smoothed " << fmt("%.4f", sig_s) << " m, online " << fmt("%.4f", sig_o)
       << " m (the RMS error the covariance claims), against RMS errors of " << fmt("%.4f", ate_s) << " and "
       << fmt("%.4f", ate_o) << " m.\n";
    md << "- Noise models against the simulated noise: mean whitened squared residual per dimension at the truth "
          "(1 if a factor's covariance matches the noise; below 1: larger than the noise):";
    for (const auto& kv : chi2) md << " " << kv.first << " " << fmt("%.3f", kv.second.first / kv.second.second) << ";";
    md << "\n";
    std::ofstream(a.out + "/consistency.md") << md.str();
  } catch (const std::exception& e) {
    std::cerr << "consistency: " << e.what() << "\n";
    return 1;
  }
  std::printf("wrote %s/consistency.{json,md}, nees_over_time.csv\n", a.out.c_str());
  return 0;
}

}  // namespace pipeline
}  // namespace til
