/// @file synthetic.cpp
/// @brief Closed-form multirotor flight and its IMU (see synthetic.h and docs/synthetic.md).
#include "toa_imu_localization/sim/synthetic.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <stdexcept>

namespace til {
namespace synthetic {

namespace {

// Amplitude shares of the three sinusoids of one axis: slow and wide, medium, fast and small.
constexpr double kAmpShare[3] = {0.55, 0.30, 0.15};
// Angular-frequency ranges [rad/s] of the three terms; chosen so that the speed is mostly 0.3-1.2 m/s (EuRoC V1_01
// averages ~0.4 m/s, peaks ~1 m/s) and the tilt stays below ~15 deg.
constexpr double kOmegaLo[3] = {0.10, 0.25, 0.55};
constexpr double kOmegaHi[3] = {0.18, 0.40, 0.80};
// Half-extent of the position excursion per axis [m]: x, y in [-3.5, 3.5], z in 1.5 +/- 1.0 (an 8 x 8 x 3 m room
// with margin to the walls, floor and ceiling).
const Vec3 kHalfExtent(3.5, 3.5, 1.0);
const Vec3 kCentre(0.0, 0.0, 1.5);
// Heading: amplitudes [rad] and frequency ranges [rad/s]: slow wide sweeps plus a faster wiggle (peak yaw rate
// ~0.5 rad/s).
constexpr double kYawAmp[3] = {1.6, 0.5, 0.15};
constexpr double kYawOmegaLo[3] = {0.04, 0.15, 0.9};
constexpr double kYawOmegaHi[3] = {0.08, 0.30, 1.4};

// RNG streams: one per purpose so that toggling noise never changes the flight shape (ARCHITECTURE.md item 9).
enum Stream : uint64_t { kShape = 0, kGyroWhite = 1, kAccWhite = 2, kGyroWalk = 3, kAccWalk = 4 };

std::mt19937_64 makeRng(uint64_t seed, Stream s) {
  std::seed_seq seq{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32), static_cast<uint32_t>(s),
                    0x746f61u};
  return std::mt19937_64(seq);
}

Vec3 normal3(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  const double x = n(rng), y = n(rng), z = n(rng);
  return Vec3(x, y, z);
}

}  // namespace

FlightTrajectory::FlightTrajectory(uint64_t seed) {
  std::mt19937_64 rng = makeRng(seed, kShape);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double two_pi = 2.0 * M_PI;
  centre_ = kCentre;
  for (int axis = 0; axis < 3; ++axis) {
    for (int k = 0; k < 3; ++k) {
      Sine& s = pos_[axis][k];
      s.amp = kAmpShare[k] * kHalfExtent[axis];
      s.omega = kOmegaLo[k] + (kOmegaHi[k] - kOmegaLo[k]) * u01(rng);
      s.phase = two_pi * u01(rng);
    }
  }
  for (int k = 0; k < 3; ++k) {
    yaw_[k].amp = kYawAmp[k];
    yaw_[k].omega = kYawOmegaLo[k] + (kYawOmegaHi[k] - kYawOmegaLo[k]) * u01(rng);
    yaw_[k].phase = two_pi * u01(rng);
  }
  yaw0_ = two_pi * u01(rng) - M_PI;
}

Vec3 FlightTrajectory::minCorner() const { return centre_ - kHalfExtent; }
Vec3 FlightTrajectory::maxCorner() const { return centre_ + kHalfExtent; }

FlightState FlightTrajectory::evaluate(double t) const {
  // Derivatives of A sin(w t + phi): A w cos, -A w^2 sin, -A w^3 cos.
  Vec3 p = centre_, v = Vec3::Zero(), a = Vec3::Zero(), j = Vec3::Zero();
  for (int axis = 0; axis < 3; ++axis) {
    for (const Sine& s : pos_[axis]) {
      const double sn = std::sin(s.omega * t + s.phase), cs = std::cos(s.omega * t + s.phase);
      const double w = s.omega;
      p[axis] += s.amp * sn;
      v[axis] += s.amp * w * cs;
      a[axis] -= s.amp * w * w * sn;
      j[axis] -= s.amp * w * w * w * cs;
    }
  }
  double psi = yaw0_, psi_d = 0.0;
  for (const Sine& s : yaw_) {
    psi += s.amp * std::sin(s.omega * t + s.phase);
    psi_d += s.amp * s.omega * std::cos(s.omega * t + s.phase);
  }

  // Thrust direction: body z || f = a - g_world, g_world = (0, 0, -g). f_z = a_z + g > 0 always here
  // (|a_z| < 1 m/s^2), so the construction below is never singular.
  const Vec3 f = a + Vec3(0.0, 0.0, kGravity);
  const Vec3 f_d = j;
  const double nf = f.norm();
  const Vec3 z = f / nf;
  const Vec3 z_d = (f_d - z * z.dot(f_d)) / nf;  // d/dt (f/|f|)
  // Heading: body x is kept in the vertical plane through x_c = (cos psi, sin psi, 0), i.e. perpendicular to
  // y_c = (-sin psi, cos psi, 0): then the horizontal projection of body x is along x_c and the ZYX yaw is psi
  // exactly (the ZYX variant of Mellinger & Kumar, ICRA 2011, eqs. 6-7).
  const Vec3 yc(-std::sin(psi), std::cos(psi), 0.0);
  const Vec3 yc_d = psi_d * Vec3(-std::cos(psi), -std::sin(psi), 0.0);
  const Vec3 u = yc.cross(z);
  const Vec3 u_d = yc_d.cross(z) + yc.cross(z_d);
  const double nu = u.norm();
  const Vec3 x = u / nu;
  const Vec3 x_d = (u_d - x * x.dot(u_d)) / nu;
  const Vec3 y = z.cross(x);
  const Vec3 y_d = z_d.cross(x) + z.cross(x_d);

  FlightState st;
  st.p_world = p;
  st.v_world = v;
  st.a_world = a;
  st.R_world_body.col(0) = x;
  st.R_world_body.col(1) = y;
  st.R_world_body.col(2) = z;
  Mat3 R_d;
  R_d.col(0) = x_d;
  R_d.col(1) = y_d;
  R_d.col(2) = z_d;
  // dR/dt = R hat(w_body)  =>  hat(w_body) = R^T dR/dt (skew by construction; average the pairs to be safe).
  const Mat3 W = st.R_world_body.transpose() * R_d;
  st.w_body_radps = 0.5 * Vec3(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1));
  st.f_body_mps2 = st.R_world_body.transpose() * f;
  st.yaw_rad = psi;
  return st;
}

FlightStream::FlightStream(const FlightOptions& opt) : opt_(opt), traj_(opt.seed) {
  if (!(opt.duration_s > 0.0)) throw std::invalid_argument("generateFlight: duration_s must be > 0");
  if (!(opt.rate_hz > 0.0)) throw std::invalid_argument("generateFlight: rate_hz must be > 0");
  const double period_ns_d = 1e9 / opt.rate_hz;
  period_ns_ = std::llround(period_ns_d);
  if (std::abs(period_ns_d - static_cast<double>(period_ns_)) > 1e-6)
    throw std::invalid_argument("generateFlight: 1e9 / rate_hz must be a whole number of ns");
  const double dt = static_cast<double>(period_ns_) * 1e-9;
  n_ = static_cast<int64_t>(std::floor(opt.duration_s / dt + 1e-9)) + 1;
  rng_gw_ = makeRng(opt.seed, kGyroWhite);
  rng_aw_ = makeRng(opt.seed, kAccWhite);
  rng_gb_ = makeRng(opt.seed, kGyroWalk);
  rng_ab_ = makeRng(opt.seed, kAccWalk);
  // Discrete-time equivalents of the continuous densities (Kalibr IMU noise model).
  sd_gw_ = opt.noise.gyro_noise_density / std::sqrt(dt);
  sd_aw_ = opt.noise.acc_noise_density / std::sqrt(dt);
  sd_gb_ = opt.noise.gyro_random_walk * std::sqrt(dt);
  sd_ab_ = opt.noise.acc_random_walk * std::sqrt(dt);
  bg_ = opt.gyro_bias0_radps;
  ba_ = opt.acc_bias0_mps2;
}

double FlightStream::startS() const { return nsToSeconds(opt_.start_ns); }

bool FlightStream::next(FlightSample* out) {
  if (k_ >= n_) return false;
  const int64_t rel_ns = k_ * period_ns_;
  const double t_rel = static_cast<double>(rel_ns) * 1e-9;
  const double t_abs = nsToSeconds(opt_.start_ns + rel_ns);
  out->stamp_ns = opt_.start_ns + rel_ns;
  out->truth = traj_.evaluate(t_rel);
  ImuSample& s = out->imu;
  s.t_s = t_abs;
  s.gyro_radps = out->truth.w_body_radps + bg_;
  s.acc_mps2 = out->truth.f_body_mps2 + ba_;
  if (opt_.white_noise) {
    s.gyro_radps += sd_gw_ * normal3(rng_gw_);
    s.acc_mps2 += sd_aw_ * normal3(rng_aw_);
  }
  out->bias.t_s = t_abs;
  out->bias.gyro_radps = bg_;
  out->bias.acc_mps2 = ba_;
  if (opt_.bias_random_walk) {
    bg_ += sd_gb_ * normal3(rng_gb_);
    ba_ += sd_ab_ * normal3(rng_ab_);
  }
  ++k_;
  return true;
}

SyntheticFlight generateFlight(const FlightOptions& opt) {
  FlightStream stream(opt);
  const size_t n = stream.numSamples();
  SyntheticFlight out;
  out.options = opt;
  out.dataset.imu_path = "synthetic";
  out.dataset.groundtruth_path = "synthetic";
  out.dataset.imu.reserve(n);
  out.dataset.groundtruth.reserve(n);
  out.v_world.reserve(n);
  out.biases.reserve(n);
  FlightSample fs;
  while (stream.next(&fs)) {
    out.dataset.imu_stamps_ns.push_back(fs.stamp_ns);
    out.dataset.groundtruth_stamps_ns.push_back(fs.stamp_ns);
    StampedPose pose;
    pose.t_s = fs.imu.t_s;
    pose.p_body_in_world = fs.truth.p_world;
    pose.q_world_body = Quat(fs.truth.R_world_body).normalized();
    out.dataset.groundtruth.push_back(pose);
    out.v_world.push_back(fs.truth.v_world);
    out.dataset.imu.push_back(fs.imu);
    out.biases.push_back(fs.bias);
  }
  return out;
}

void writeFlight(const std::string& dir, const SyntheticFlight& flight) {
  namespace fs = std::filesystem;
  const fs::path root(dir);
  const fs::path mav0 = root / "mav0";
  const std::vector<int64_t>& ns = flight.dataset.imu_stamps_ns;
  writeEurocImuCsv((mav0 / "imu0" / "data.csv").string(), flight.dataset.imu, ns);
  writeImuBiasCsv((mav0 / "imu0" / "true_biases.csv").string(), flight.biases, ns);
  writeEurocGroundTruthCsv((mav0 / "state_groundtruth_estimate0" / "data.csv").string(), flight.dataset.groundtruth,
                           flight.v_world, flight.biases, ns);
  writeTum((root / "groundtruth_tum.txt").string(), flight.dataset.groundtruth);

  const FlightOptions& o = flight.options;
  const auto writeText = [](const fs::path& p, const std::string& text) {
    std::ofstream f(p);
    f << text;
    if (!f) throw DatasetError(p.string() + ": cannot write");
  };
  char buf[2048];
  std::snprintf(buf, sizeof(buf),
                "# Synthetic EuRoC-like IMU (see docs/synthetic.md). Noise densities actually used.\n"
                "sensor_type: imu\n"
                "comment: synthetic ADIS16448-like IMU\n"
                "T_BS:\n  cols: 4\n  rows: 4\n  data: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,\n"
                "         0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]\n"
                "rate_hz: %.17g\n"
                "gyroscope_noise_density: %.17g\n"
                "gyroscope_random_walk: %.17g\n"
                "accelerometer_noise_density: %.17g\n"
                "accelerometer_random_walk: %.17g\n",
                o.rate_hz, o.white_noise ? o.noise.gyro_noise_density : 0.0,
                o.bias_random_walk ? o.noise.gyro_random_walk : 0.0, o.white_noise ? o.noise.acc_noise_density : 0.0,
                o.bias_random_walk ? o.noise.acc_random_walk : 0.0);
  writeText(mav0 / "imu0" / "sensor.yaml", buf);
  std::snprintf(buf, sizeof(buf),
                "# Options of the synthetic flight in this folder (toa_imu_localization make_synthetic).\n"
                "seed: %llu\n"
                "duration_s: %.17g\n"
                "rate_hz: %.17g\n"
                "start_ns: %lld\n"
                "samples: %zu\n"
                "white_noise: %s\n"
                "bias_random_walk: %s\n"
                "gyro_bias0_radps: [%.17g, %.17g, %.17g]\n"
                "acc_bias0_mps2: [%.17g, %.17g, %.17g]\n"
                "gyro_noise_density: %.17g\n"
                "gyro_random_walk: %.17g\n"
                "acc_noise_density: %.17g\n"
                "acc_random_walk: %.17g\n"
                "gravity_world_mps2: [0, 0, %.17g]\n",
                static_cast<unsigned long long>(o.seed), o.duration_s, o.rate_hz,
                static_cast<long long>(o.start_ns), flight.dataset.imu.size(), o.white_noise ? "true" : "false",
                o.bias_random_walk ? "true" : "false", o.gyro_bias0_radps.x(), o.gyro_bias0_radps.y(),
                o.gyro_bias0_radps.z(), o.acc_bias0_mps2.x(), o.acc_bias0_mps2.y(), o.acc_bias0_mps2.z(),
                o.noise.gyro_noise_density, o.noise.gyro_random_walk, o.noise.acc_noise_density,
                o.noise.acc_random_walk, -kGravity);
  writeText(root / "synthetic.yaml", buf);
}

}  // namespace synthetic
}  // namespace til
