// Synthetic flight: determinism, room bounds and speeds, IMU consistent with the ground truth (finite differences of
// the poses, and RK4 integration of the noise-free IMU back to the trajectory), noise statistics, files.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "toa_imu_localization/common/so3.h"
#include "toa_imu_localization/sim/synthetic.h"

namespace fs = std::filesystem;
using namespace til;
using namespace til::synthetic;

namespace {

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::path(TIL_BINARY_DIR) / "test_tmp" / "synthetic" / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

const Vec3 kG(0.0, 0.0, -kGravity);

struct NavState {
  Quat q;
  Vec3 v, p;
};

/// d/dt of (q, v, p) under body rate w and specific force f: q' = 1/2 q (0, w), v' = R f + g, p' = v.
/// Classic RK4 on the quaternion's 4 components (normalised after each full step) is 4th order; composing
/// q Exp(w_avg h) instead would drop the coning term and be only 2nd order.
struct Deriv {
  Eigen::Vector4d dq;
  Vec3 dv, dp;
};
Deriv deriv(const NavState& s, const Vec3& w, const Vec3& f) {
  const Quat qw = s.q * Quat(0.0, w.x(), w.y(), w.z());
  return {0.5 * qw.coeffs(), s.q.normalized() * f + kG, s.v};
}
NavState step(const NavState& s, const Deriv& d, double h) {
  NavState o{s.q, s.v + d.dv * h, s.p + d.dp * h};
  o.q.coeffs() = s.q.coeffs() + d.dq * h;
  return o;
}

}  // namespace

TEST(Synthetic, SameSeedGivesIdenticalFiles) {
  FlightOptions o;
  o.duration_s = 5.0;
  o.seed = 7;
  const fs::path a = tempDir("a"), b = tempDir("b"), c = tempDir("c");
  writeFlight(a.string(), generateFlight(o));
  writeFlight(b.string(), generateFlight(o));
  o.seed = 8;
  writeFlight(c.string(), generateFlight(o));
  for (const char* f : {"mav0/imu0/data.csv", "mav0/state_groundtruth_estimate0/data.csv", "mav0/imu0/true_biases.csv",
                        "groundtruth_tum.txt", "synthetic.yaml", "mav0/imu0/sensor.yaml"}) {
    const std::string sa = slurp(a / f);
    EXPECT_FALSE(sa.empty()) << f;
    EXPECT_EQ(sa, slurp(b / f)) << f;
  }
  EXPECT_NE(slurp(a / "mav0/imu0/data.csv"), slurp(c / "mav0/imu0/data.csv"));
  EXPECT_NE(slurp(a / "groundtruth_tum.txt"), slurp(c / "groundtruth_tum.txt"));
}

TEST(Synthetic, NoiseDoesNotChangeTheFlight) {
  FlightOptions noisy;
  noisy.duration_s = 2.0;
  FlightOptions clean = FlightOptions::noiseFree();
  clean.duration_s = 2.0;
  const auto a = generateFlight(noisy), b = generateFlight(clean);
  ASSERT_EQ(a.dataset.groundtruth.size(), b.dataset.groundtruth.size());
  for (size_t k = 0; k < a.dataset.groundtruth.size(); ++k)
    ASSERT_EQ(a.dataset.groundtruth[k].p_body_in_world, b.dataset.groundtruth[k].p_body_in_world);
}

TEST(Synthetic, StaysInTheRoomAtEurocSpeeds) {
  for (uint64_t seed : {1, 2, 3}) {
    FlightOptions o = FlightOptions::noiseFree();
    o.duration_s = 600.0;
    o.seed = seed;
    const auto f = generateFlight(o);
    ASSERT_EQ(f.dataset.imu.size(), 120001u);  // 600 s at 200 Hz, both ends included
    EXPECT_DOUBLE_EQ(f.dataset.imu.front().t_s, 1.0);
    double vsum = 0.0, vmax = 0.0, tilt_max = 0.0;
    for (size_t k = 0; k < f.v_world.size(); ++k) {
      const Vec3& p = f.dataset.groundtruth[k].p_body_in_world;
      ASSERT_TRUE(p.x() >= -4 && p.x() <= 4 && p.y() >= -4 && p.y() <= 4 && p.z() >= 0.3 && p.z() <= 2.7) << k;
      vsum += f.v_world[k].norm();
      vmax = std::max(vmax, f.v_world[k].norm());
      const Vec3 z = f.dataset.groundtruth[k].q_world_body * Vec3::UnitZ();
      tilt_max = std::max(tilt_max, std::acos(z.z()));
    }
    const double vmean = vsum / f.v_world.size();
    // EuRoC V1_01 flies 58.6 m in 143.6 s (0.41 m/s mean) and peaks near 1 m/s; allow 0.3-0.8 mean, <= 1.6 peak.
    EXPECT_GT(vmean, 0.3) << seed;
    EXPECT_LT(vmean, 0.8) << seed;
    EXPECT_LT(vmax, 1.6) << seed;
    EXPECT_LT(tilt_max, 15.0 * M_PI / 180.0) << seed;  // a gentle ("easy") flight
  }
}

TEST(Synthetic, ImuMatchesFiniteDifferencesOfThePoses) {
  const FlightTrajectory tr(5);
  for (double t : {0.0, 3.3, 17.9, 42.0, 123.4, 3599.0}) {
    const FlightState s = tr.evaluate(t);
    // Central differences: h = 1e-4 s makes the O(h^2) truncation ~1e-9 and the rounding eps/h ~ 2e-12.
    const double h = 1e-4;
    const FlightState sm = tr.evaluate(t - h), sp = tr.evaluate(t + h);
    const Vec3 w_fd = so3::Log(sm.R_world_body.transpose() * sp.R_world_body) / (2 * h);
    EXPECT_LT((w_fd - s.w_body_radps).norm(), 1e-8) << t;  // 1e-8 rad/s: h^2 |w''| ~ 1e-9 plus rounding
    const Vec3 v_fd = (sp.p_world - sm.p_world) / (2 * h);
    EXPECT_LT((v_fd - s.v_world).norm(), 1e-8) << t;  // same budget for the velocity
    // Second difference: h = 1e-3 s balances truncation h^2/12 |p''''| (~1e-8) and rounding eps |p|/h^2 (~1e-9).
    const double H = 1e-3;
    const Vec3 a_fd = (tr.evaluate(t + H).p_world - 2 * s.p_world + tr.evaluate(t - H).p_world) / (H * H);
    const Vec3 f_fd = s.R_world_body.transpose() * (a_fd - kG);
    EXPECT_LT((f_fd - s.f_body_mps2).norm(), 1e-6) << t;  // 1e-6 m/s^2: 100x the truncation estimate
    // Multirotor attitude: body z along the thrust, so the specific force has no x/y part; heading = ZYX yaw.
    EXPECT_LT(s.f_body_mps2.head<2>().norm(), 1e-12) << t;  // exact up to rounding of a ~10 m/s^2 vector
    EXPECT_NEAR(std::remainder(std::atan2(s.R_world_body(1, 0), s.R_world_body(0, 0)) - s.yaw_rad, 2 * M_PI), 0.0,
                1e-12);  // rounding only
    EXPECT_LT((s.R_world_body.transpose() * s.R_world_body - Mat3::Identity()).norm(), 1e-14);  // orthonormal
  }
}

TEST(Synthetic, NoiseFreeImuIntegratesBackToTheGroundTruth) {
  FlightOptions o = FlightOptions::noiseFree();
  o.duration_s = 60.0;
  o.seed = 3;
  const auto f = generateFlight(o);
  const auto& imu = f.dataset.imu;
  const auto& gt = f.dataset.groundtruth;
  // RK4 with step 2 dt: the samples k, k+1, k+2 are the begin, midpoint and end values the method needs.
  NavState s{gt[0].q_world_body, f.v_world[0], gt[0].p_body_in_world};
  double max_p = 0.0, max_v = 0.0, max_r = 0.0;
  for (size_t k = 0; k + 2 < imu.size(); k += 2) {
    const double h = imu[k + 2].t_s - imu[k].t_s;
    const Deriv k1 = deriv(s, imu[k].gyro_radps, imu[k].acc_mps2);
    const Deriv k2 = deriv(step(s, k1, h / 2), imu[k + 1].gyro_radps, imu[k + 1].acc_mps2);
    const Deriv k3 = deriv(step(s, k2, h / 2), imu[k + 1].gyro_radps, imu[k + 1].acc_mps2);
    const Deriv k4 = deriv(step(s, k3, h), imu[k + 2].gyro_radps, imu[k + 2].acc_mps2);
    const Deriv avg{(k1.dq + 2 * k2.dq + 2 * k3.dq + k4.dq) / 6,
                    (k1.dv + 2 * k2.dv + 2 * k3.dv + k4.dv) / 6, (k1.dp + 2 * k2.dp + 2 * k3.dp + k4.dp) / 6};
    s = step(s, avg, h);
    s.q.normalize();
    const auto& g = gt[k + 2];
    max_p = std::max(max_p, (s.p - g.p_body_in_world).norm());
    max_v = std::max(max_v, (s.v - f.v_world[k + 2]).norm());
    max_r = std::max(max_r, so3::Log((g.q_world_body.conjugate() * s.q).toRotationMatrix()).norm());
  }
  // Any inconsistency (a sign, a frame, a missing gravity term, a rate off by 1e-6 rad/s) gives millimetres to
  // metres over 60 s. RK4 with a 10 ms step on this smooth flight leaves ~1e-9 m / 3e-12 rad (it converges as h^4:
  // 1.3e-8 m at 20 ms, 5e-11 m at 5 ms, checked with analytic mid-points). Bounds: 100x those.
  EXPECT_LT(max_p, 1e-7);
  EXPECT_LT(max_v, 1e-8);
  EXPECT_LT(max_r, 1e-9);
  RecordProperty("max_position_error_m", std::to_string(max_p));
  std::printf("RK4 over 60 s: max |dp| %.3g m, |dv| %.3g m/s, |dR| %.3g rad\n", max_p, max_v, max_r);
}

TEST(Synthetic, NoiseAndBiasFollowTheDensities) {
  FlightOptions o;
  o.duration_s = 100.0;  // 20001 samples x 3 axes: sample std known to ~0.3 % (1/sqrt(2N))
  const auto f = generateFlight(o);
  FlightOptions c = o;
  c.white_noise = false;
  c.bias_random_walk = false;
  const auto clean = generateFlight(c);
  const double dt = 0.005;
  double ssg = 0.0, ssa = 0.0, ssbg = 0.0, ssba = 0.0;
  const size_t n = f.dataset.imu.size();
  for (size_t k = 0; k < n; ++k) {
    // Truth = clean flight (initial bias only); measured - truth - true bias = white noise.
    const Vec3 ng = f.dataset.imu[k].gyro_radps - (clean.dataset.imu[k].gyro_radps - o.gyro_bias0_radps) -
                    f.biases[k].gyro_radps;
    const Vec3 na = f.dataset.imu[k].acc_mps2 - (clean.dataset.imu[k].acc_mps2 - o.acc_bias0_mps2) -
                    f.biases[k].acc_mps2;
    ssg += ng.squaredNorm();
    ssa += na.squaredNorm();
    if (k > 0) {
      ssbg += (f.biases[k].gyro_radps - f.biases[k - 1].gyro_radps).squaredNorm();
      ssba += (f.biases[k].acc_mps2 - f.biases[k - 1].acc_mps2).squaredNorm();
    }
  }
  EXPECT_EQ(f.biases.front().gyro_radps, o.gyro_bias0_radps);
  EXPECT_EQ(f.biases.front().acc_mps2, o.acc_bias0_mps2);
  const double sg = std::sqrt(ssg / (3 * n)), sa = std::sqrt(ssa / (3 * n));
  const double sbg = std::sqrt(ssbg / (3 * (n - 1))), sba = std::sqrt(ssba / (3 * (n - 1)));
  // 3 % = 10 standard errors of a std estimated from 60000 samples: fails only on a wrong scale (e.g. sqrt(dt) vs dt).
  const double kRel = 0.03;
  EXPECT_NEAR(sg / (o.noise.gyro_noise_density / std::sqrt(dt)), 1.0, kRel);
  EXPECT_NEAR(sa / (o.noise.acc_noise_density / std::sqrt(dt)), 1.0, kRel);
  EXPECT_NEAR(sbg / (o.noise.gyro_random_walk * std::sqrt(dt)), 1.0, kRel);
  EXPECT_NEAR(sba / (o.noise.acc_random_walk * std::sqrt(dt)), 1.0, kRel);
}

TEST(Synthetic, FilesReadBackExactly) {
  FlightOptions o;
  o.duration_s = 3.0;
  const auto f = generateFlight(o);
  const fs::path d = tempDir("files");
  writeFlight(d.string(), f);
  const Dataset ds = loadDataset(d.string());
  ASSERT_EQ(ds.imu.size(), 601u);
  ASSERT_EQ(ds.groundtruth.size(), 601u);
  EXPECT_EQ(ds.imu_stamps_ns.front(), 1000000000LL);
  EXPECT_EQ(ds.imu_stamps_ns.back(), 4000000000LL);
  for (size_t k = 0; k < ds.imu.size(); ++k) {
    // Shortest round-trip printing: equality, not a tolerance.
    ASSERT_EQ(ds.imu[k].gyro_radps, f.dataset.imu[k].gyro_radps);
    ASSERT_EQ(ds.imu[k].acc_mps2, f.dataset.imu[k].acc_mps2);
    ASSERT_EQ(ds.groundtruth[k].p_body_in_world, f.dataset.groundtruth[k].p_body_in_world);
  }
  const auto b = readImuBiasCsv((d / "mav0/imu0/true_biases.csv").string());
  ASSERT_EQ(b.size(), f.biases.size());
  EXPECT_EQ(b.back().acc_mps2, f.biases.back().acc_mps2);
  const Trajectory tum = readTum((d / "groundtruth_tum.txt").string());
  ASSERT_EQ(tum.size(), 601u);
  EXPECT_NEAR((tum.back().p_body_in_world - f.dataset.groundtruth.back().p_body_in_world).norm(), 0.0,
              1e-9);  // TUM keeps 9 decimals
}

TEST(Synthetic, RejectsBadOptions) {
  FlightOptions o;
  o.duration_s = 0.0;
  EXPECT_THROW(generateFlight(o), std::invalid_argument);
  o.duration_s = 1.0;
  o.rate_hz = 300.0;  // 3.333... ms is not a whole number of ns
  EXPECT_THROW(generateFlight(o), std::invalid_argument);
}

TEST(Synthetic, TheStreamGivesGenerateFlightsSamplesBitForBit) {
  // The constant-memory stream (day-long benchmarks) and the stored flight are one generator: every IMU sample, the
  // true pose and the biases equal to the last bit, and the stream ends where the flight does.
  synthetic::FlightOptions o;
  o.duration_s = 20.0;
  o.seed = 5;
  const auto flight = synthetic::generateFlight(o);
  synthetic::FlightStream stream(o);
  synthetic::FlightSample s;
  size_t k = 0;
  while (stream.next(&s)) {
    ASSERT_LT(k, flight.dataset.imu.size());
    EXPECT_EQ(s.imu.t_s, flight.dataset.imu[k].t_s);
    EXPECT_EQ(s.imu.gyro_radps, flight.dataset.imu[k].gyro_radps);
    EXPECT_EQ(s.imu.acc_mps2, flight.dataset.imu[k].acc_mps2);
    EXPECT_EQ(s.truth.p_world, flight.dataset.groundtruth[k].p_body_in_world);
    EXPECT_EQ(s.bias.acc_mps2, flight.biases[k].acc_mps2);
    ++k;
  }
  EXPECT_EQ(k, flight.dataset.imu.size());
  EXPECT_EQ(stream.numSamples(), k);
}
