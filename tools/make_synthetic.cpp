// make_synthetic: write a seeded synthetic EuRoC-like flight (IMU + ground truth) as an official EuRoC folder.
// See docs/synthetic.md for the flight and the files written.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "toa_imu_localization/sim/synthetic.h"

namespace {

const char* kUsage =
    "Usage: make_synthetic --out DIR [--duration S] [--seed N] [--no-noise] [--help]\n"
    "Write a synthetic EuRoC-like flight in an 8 x 8 x 3 m room: DIR/mav0/imu0/data.csv (200 Hz IMU),\n"
    "DIR/mav0/state_groundtruth_estimate0/data.csv (200 Hz pose, velocity, biases), DIR/mav0/imu0/true_biases.csv,\n"
    "DIR/groundtruth_tum.txt and DIR/synthetic.yaml.\n"
    "  --out DIR       output folder (created)\n"
    "  --duration S    flight length in seconds (default 90; e.g. 3600 for a 1-hour run)\n"
    "  --seed N        flight shape and noise seed (default 1)\n"
    "  --no-noise      perfect IMU: no white noise, no bias random walk, zero biases\n";

[[noreturn]] void usageError(const std::string& msg) {
  std::fprintf(stderr, "make_synthetic: %s\n%s", msg.c_str(), kUsage);
  std::exit(2);
}

double parseNumber(const std::string& opt, const char* s) {
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || !std::isfinite(v)) usageError(opt + " expects a number, got '" + s + "'");
  return v;
}

// What was written: samples, duration, path length, speeds, tilt and the box the flight stays in.
void printSummary(const std::string& out, const til::synthetic::SyntheticFlight& f, uint64_t seed, bool noise) {
  double len = 0.0, vmax = 0.0, vsum = 0.0, tilt_max = 0.0;
  til::Vec3 lo = til::Vec3::Constant(1e9), hi = -lo;
  for (size_t k = 0; k < f.v_world.size(); ++k) {
    const auto& p = f.dataset.groundtruth[k];
    if (k > 0) len += (p.p_body_in_world - f.dataset.groundtruth[k - 1].p_body_in_world).norm();
    vmax = std::max(vmax, f.v_world[k].norm());
    vsum += f.v_world[k].norm();
    lo = lo.cwiseMin(p.p_body_in_world);
    hi = hi.cwiseMax(p.p_body_in_world);
    const double cz = (p.q_world_body * til::Vec3::UnitZ()).z();
    tilt_max = std::max(tilt_max, std::acos(std::min(1.0, cz)) * 180.0 / M_PI);
  }
  std::printf("make_synthetic: wrote %s: %zu samples, %.1f s, seed %llu, %s\n", out.c_str(), f.dataset.imu.size(),
              f.dataset.imu.back().t_s - f.dataset.imu.front().t_s, static_cast<unsigned long long>(seed),
              noise ? "ADIS16448 noise + bias random walk" : "noise-free");
  std::printf("  path %.1f m, speed mean %.2f max %.2f m/s, max tilt %.1f deg, box [%.2f %.2f %.2f]..[%.2f %.2f %.2f] m\n",
              len, vsum / f.v_world.size(), vmax, tilt_max, lo.x(), lo.y(), lo.z(), hi.x(), hi.y(), hi.z());
}

}  // namespace

int main(int argc, char** argv) {
  std::string out;
  til::synthetic::FlightOptions opt;
  bool noise = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> const char* {
      if (i + 1 >= argc) usageError(a + " needs a value");
      return argv[++i];
    };
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a == "--out") {
      out = value();
    } else if (a == "--duration") {
      opt.duration_s = parseNumber(a, value());
      if (!(opt.duration_s > 0.0)) usageError("--duration must be > 0");
    } else if (a == "--seed") {
      const double s = parseNumber(a, argv[i + 1 < argc ? i + 1 : i]);
      value();
      if (s < 0 || s != std::floor(s)) usageError("--seed must be a non-negative integer");
      opt.seed = static_cast<uint64_t>(s);
    } else if (a == "--no-noise") {
      noise = false;
    } else {
      usageError("unknown option '" + a + "'");
    }
  }
  if (out.empty()) usageError("--out DIR is required");
  if (!noise) {
    const auto clean = til::synthetic::FlightOptions::noiseFree();
    opt.white_noise = clean.white_noise;
    opt.bias_random_walk = clean.bias_random_walk;
    opt.gyro_bias0_radps = clean.gyro_bias0_radps;
    opt.acc_bias0_mps2 = clean.acc_bias0_mps2;
  }
  try {
    const til::synthetic::SyntheticFlight f = til::synthetic::generateFlight(opt);
    til::synthetic::writeFlight(out, f);
    printSummary(out, f, opt.seed, noise);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_synthetic: %s\n", e.what());
    return 1;
  }
  return 0;
}
