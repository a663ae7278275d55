#include "helpers/sim_flight.h"

#include "toa_imu_localization/common/so3.h"

namespace til {
namespace testing {

namespace {
Vec3 pos(double t) { return Vec3(2.0 * std::cos(0.5 * t), 2.0 * std::sin(0.7 * t), 1.5 + 0.5 * std::sin(0.3 * t)); }
Vec3 acc(double t) {
  return Vec3(-0.5 * 0.5 * 2.0 * std::cos(0.5 * t), -0.7 * 0.7 * 2.0 * std::sin(0.7 * t),
              -0.3 * 0.3 * 0.5 * std::sin(0.3 * t));
}
Mat3 rot(double t) {
  return so3::Exp(Vec3(0, 0, 1.0 + 0.8 * std::sin(0.2 * t))) * so3::Exp(Vec3(0, 0.1 * std::sin(0.5 * t), 0)) *
         so3::Exp(Vec3(0.1 * std::cos(0.4 * t), 0, 0));
}
}  // namespace

Pose3 simPose(double t) { return Pose3{rot(t), pos(t)}; }
Vec3 simVelocity(double t) {
  return Vec3(-0.5 * 2.0 * std::sin(0.5 * t), 0.7 * 2.0 * std::cos(0.7 * t), 0.3 * 0.5 * std::cos(0.3 * t));
}

SimFlight simulateFlight(double duration_s, double noise_scale, const Vec3& b_g, const Vec3& b_a, std::uint64_t seed) {
  SimFlight f;
  const double dt = 0.005;
  const Vec3 g(0, 0, -kGravity);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> N01(0.0, 1.0);
  const double sg = noise_scale * 1.6968e-4 / std::sqrt(dt), sa = noise_scale * 2.0e-3 / std::sqrt(dt);
  const int n = int(std::round(duration_s / dt));
  for (int k = 0; k <= n; ++k) {
    const double t = k * dt;
    // The sample is held over [t, t + dt): use the interval-average rate and the mid-interval specific force
    // so that the zero-order-hold integration follows the analytic flight to O(dt^2).
    const double tm = t + 0.5 * dt;
    const Vec3 w = so3::Log(rot(t).transpose() * rot(t + dt)) / dt;
    const Vec3 a = rot(tm).transpose() * (acc(tm) - g);
    ImuSample s;
    s.t_s = t;
    s.gyro_radps = w + b_g + sg * Vec3(N01(rng), N01(rng), N01(rng));
    s.acc_mps2 = a + b_a + sa * Vec3(N01(rng), N01(rng), N01(rng));
    f.imu.push_back(s);
    StampedPose p;
    p.t_s = t;
    p.q_world_body = Quat(rot(t));
    p.p_body_in_world = pos(t);
    f.truth.push_back(p);
    f.velocity.push_back(simVelocity(t));
  }
  return f;
}

std::vector<RangeMeasurement> simulateRanges(double duration_s, double rate_hz, const std::vector<BaseStation>& bss,
                                             double sigma_m, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> N01(0.0, 1.0);
  std::vector<RangeMeasurement> out;
  const int n = int(std::floor(duration_s * rate_hz + 1e-9));
  for (int k = 0; k <= n; ++k) {
    const double t = k / rate_hz;
    for (const auto& bs : bss) {
      RangeMeasurement r;
      r.t_s = t;
      r.bs_id = bs.id;
      r.true_range_m = (pos(t) - bs.p_in_world).norm();
      r.range_m = r.true_range_m + sigma_m * N01(rng);
      r.sigma_m = sigma_m;
      out.push_back(r);
    }
  }
  return out;
}

}  // namespace testing
}  // namespace til
