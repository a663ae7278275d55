// bench_toa: speed of the TOA signal layer (single thread) and the FFT comparison that chose the FFT.
#include <fftw3.h>
#include <mrpt/math/CVectorDynamic.h>
#include <mrpt/math/fourier.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>
#include <unsupported/Eigen/FFT>
#include <vector>

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/radio/toa_generator.h"

using namespace til;
using namespace til::radio;
using Clock = std::chrono::steady_clock;

namespace {

const char* kUsage = R"(Usage: bench_toa [--data DIR] [--bs-file FILE] [--num-bs K] [--scenario NAME] [--repeat N] [--no-fft]
Times the TOA generation of the base stations (default: all 5 of config/base_stations.yaml) over the ground truth at 5 Hz (single thread), in paper and refined
mode, best of N repeats [3]; then times one complex FFT of size 4096 with FFTW (ESTIMATE and MEASURE plans),
Eigen's FFT (kissfft backend) and MRPT's fft_real (real input only).
  --data DIR       ground truth [data/euroc_V1_01_easy]
  --bs-file FILE   deployment file [config/base_stations.yaml]
  --num-bs K       the first K base stations of --bs-file [all]
  --scenario NAME  scenario [mmmagic_indoor_los] (the 400 MHz case of the speed target)
  --realistic NAME second scenario, with geometry + NLOS + link budget [inh_mixed_office_400mhz]; "none" skips it
)";

template <typename F>
double bestOf(int repeat, F&& f) {
  double best = 1e300;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = Clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return best;
}

void benchFft() {
  const int n = 4096, reps = 2000;
  std::vector<std::complex<double>> in(n), out(n);
  for (int i = 0; i < n; ++i) in[i] = std::complex<double>(std::sin(0.1 * i), std::cos(0.37 * i));
  for (unsigned flags : {FFTW_ESTIMATE, FFTW_MEASURE}) {
    std::vector<std::complex<double>> a(in);
    fftw_plan p = fftw_plan_dft_1d(n, reinterpret_cast<fftw_complex*>(a.data()), reinterpret_cast<fftw_complex*>(out.data()),
                                   FFTW_BACKWARD, flags);
    const double t = bestOf(3, [&] { for (int r = 0; r < reps; ++r) fftw_execute(p); }) / reps;
    std::printf("  FFTW3 %-8s complex 4096: %7.2f us\n", flags == FFTW_ESTIMATE ? "ESTIMATE" : "MEASURE", t * 1e6);
    fftw_destroy_plan(p);
  }
  Eigen::FFT<double> efft;
  std::vector<std::complex<double>> eo(n);
  efft.inv(eo, in);
  const double te = bestOf(3, [&] { for (int r = 0; r < reps; ++r) efft.inv(eo, in); }) / reps;
  std::printf("  Eigen::FFT (kissfft) complex 4096: %7.2f us\n", te * 1e6);
  mrpt::math::CVectorFloat re(n), ore, oim, omag;
  for (int i = 0; i < n; ++i) re[i] = static_cast<float>(in[i].real());
  const double tm = bestOf(3, [&] { for (int r = 0; r < reps / 4; ++r) mrpt::math::fft_real(re, ore, oim, omag); }) / (reps / 4);
  std::printf("  MRPT fft_real (float, REAL input) 4096: %7.2f us (a complex FFT would need two)\n", tm * 1e6);
}

}  // namespace

int main(int argc, char** argv) {
  std::string data = TIL_EUROC_DIR, scenario = "mmmagic_indoor_los", realistic = "inh_mixed_office_400mhz";
  std::string bs_file = TIL_DEFAULT_BS_FILE;
  int repeat = 3, num_bs = 0;
  bool fft = true;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    auto need = [&]() -> std::string {
      if (i + 1 >= argc) { std::cerr << "bench_toa: " << s << " needs a value\n"; std::exit(2); }
      return argv[++i];
    };
    if (s == "--help" || s == "-h") { std::cout << kUsage; return 0; }
    else if (s == "--data") data = need();
    else if (s == "--scenario") scenario = need();
    else if (s == "--realistic") realistic = need();
    else if (s == "--bs-file") bs_file = need();
    else if (s == "--num-bs") num_bs = std::stoi(need());
    else if (s == "--repeat") repeat = std::stoi(need());
    else if (s == "--no-fft") fft = false;
    else { std::cerr << "bench_toa: unknown option '" << s << "' (see --help)\n"; return 2; }
  }
  try {
    const Trajectory gt = loadGroundTruth(data);
    ToaGeneratorConfig cfg;
    cfg.scenario = loadScenario(std::string(TIL_SOURCE_DIR) + "/config/scenarios", scenario);
    cfg.base_stations = loadStations(bs_file, num_bs);
    const auto track = sampleTrajectory(gt, cfg.epoch_rate_hz);
    std::printf("bench_toa: %s, %zu epochs x %zu BSs (%.1f s of ground truth), single thread, best of %d\n",
                scenario.c_str(), track.size(), cfg.base_stations.size(), gt.back().t_s - gt.front().t_s, repeat);
    auto run = [&](ToaGeneratorConfig& c) {
      for (DetectionMode m : {DetectionMode::kPaper, DetectionMode::kRefined}) {
        c.mode = m;
        size_t count = 0;
        const double t = bestOf(repeat, [&] {
          ToaGenerator g(c);
          count = g.generateSeries(gt).size();
        });
        std::printf("  %-7s mode: %6.3f s for %zu ranges (%.1f us per range)  [target <= 2 s]\n", toString(m), t, count,
                    1e6 * t / count);
      }
    };
    run(cfg);
    if (realistic != "none") {
      ToaGeneratorConfig rc = cfg;
      rc.scenario = loadScenario(std::string(TIL_SOURCE_DIR) + "/config/scenarios", realistic);
      std::printf("bench_toa: %s (los_mode %s, %zu obstacles, link budget %s, NLOS channel), %zu epochs x %zu BSs\n",
                  realistic.c_str(), toString(rc.scenario.los_mode), rc.scenario.environment.obstacles.size(),
                  rc.scenario.link_budget.enabled ? "on" : "off", track.size(), rc.base_stations.size());
      run(rc);
    }
    if (fft) benchFft();
  } catch (const std::exception& e) {
    std::cerr << "bench_toa: error: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
