#include "toa_imu_localization/pipeline/estimator.h"

#include <chrono>
#include <cmath>
#include <sstream>

#include "toa_imu_localization/backend/imu_factor.h"
#include "toa_imu_localization/backend/prior_factors.h"
#include "toa_imu_localization/backend/range_factor.h"
#include "toa_imu_localization/baseline/epoch_filter.h"
#include "toa_imu_localization/common/so3.h"

namespace til {
namespace pipeline {

using namespace backend;

std::vector<std::string> EstimatorParams::validate() const {
  std::vector<std::string> p = imu.validate();
  for (const auto& s : smoother.validate()) p.push_back(s);
  for (const auto& s : grid().validate("node_rate_hz", "node")) p.push_back(s);
  auto positive = [&](double v, const char* name) {
    if (!(v > 0.0) || !std::isfinite(v)) p.push_back(std::string(name) + " must be positive and finite");
  };
  positive(prior_rot_sigma_rad, "prior_rot_sigma_rad");
  positive(prior_pos_sigma_m, "prior_pos_sigma_m");
  positive(prior_vel_sigma_mps, "prior_vel_sigma_mps");
  positive(prior_bias_gyro_sigma, "prior_bias_gyro_sigma");
  positive(prior_bias_acc_sigma, "prior_bias_acc_sigma");
  positive(bs_prior_sigma_m, "bs_prior_sigma_m");
  positive(range_robust_threshold, "range_robust_threshold");
  positive(imu_gap_gyro_noise_density, "imu_gap_gyro_noise_density");
  if (!(range_gate_sigmas >= 0.0) || !std::isfinite(range_gate_sigmas))
    p.push_back("range_gate_sigmas must be >= 0 and finite (0: no gate)");
  if (range_gate_reopen_epochs < 1) p.push_back("range_gate_reopen_epochs must be >= 1");
  positive(imu_gap_acc_noise_density, "imu_gap_acc_noise_density");
  try {
    RobustKernel::fromString(range_robust_kernel, range_robust_threshold);
  } catch (const std::exception& e) {
    p.push_back(std::string("range_robust_kernel: ") + e.what());
  }
  if (!lever_arm_body_m.allFinite()) p.push_back("lever_arm_body_m must be finite");
  return p;
}

ParamTable EstimatorParams::table() {
  ParamTable t = baseline::imuNoiseTable(&imu);
  t.add("integration_sigma", &imu.integration_sigma).add("relinearize_threshold", &smoother.relinearize_threshold);
  t.add("relinearize_skip", &smoother.relinearize_skip).add("wildfire_threshold", &smoother.wildfire_threshold);
  t.add("node_rate_hz", &node_rate_hz).add("prior_rot_sigma_rad", &prior_rot_sigma_rad);
  t.add("prior_pos_sigma_m", &prior_pos_sigma_m).add("prior_vel_sigma_mps", &prior_vel_sigma_mps);
  t.add("prior_bias_gyro_sigma", &prior_bias_gyro_sigma).add("prior_bias_acc_sigma", &prior_bias_acc_sigma);
  t.add("bs_prior_sigma_m", &bs_prior_sigma_m).add("range_time_tolerance_s", &range_time_tolerance_s);
  t.add("range_sigma_floor_m", &range_sigma_floor_m).add("max_range_m", &max_range_m);
  t.add("max_imu_gap_s", &max_imu_gap_s).add("range_robust_kernel", &range_robust_kernel);
  t.add("range_robust_threshold", &range_robust_threshold).add("lever_arm_body_m", &lever_arm_body_m);
  t.add("imu_gap_gyro_noise_density", &imu_gap_gyro_noise_density);
  t.add("range_gate_sigmas", &range_gate_sigmas).add("range_gate_reopen_epochs", &range_gate_reopen_epochs);
  t.add("imu_gap_acc_noise_density", &imu_gap_acc_noise_density);
  t.add("relinearize_max_depth", &smoother.relinearize_max_depth);
  t.add("relinearize_deep_factor", &smoother.relinearize_deep_factor);
  t.add("backsubstitute_max_groups", &smoother.backsubstitute_max_groups);
  return t;
}

EpochGridParams EstimatorParams::grid() const {
  return {node_rate_hz, range_time_tolerance_s, range_sigma_floor_m, max_range_m, max_imu_gap_s, base_stations};
}

void Estimator::retune(const EstimatorParams& p) {
  EstimatorParams next = params_;
  next.range_robust_kernel = p.range_robust_kernel;
  next.range_robust_threshold = p.range_robust_threshold;
  next.range_gate_sigmas = p.range_gate_sigmas;
  next.smoother.relinearize_threshold = p.smoother.relinearize_threshold;
  throwIfInvalid("estimator parameters", next.validate());
  const RobustKernel kernel = RobustKernel::fromString(next.range_robust_kernel, next.range_robust_threshold);
  smoother_.setParams(next.smoother);  // valid: checked by next.validate() above
  kernel_ = kernel;
  params_ = next;
}

void Estimator::integratePiece(const ImuPiece& p, Preintegration* pim) const {
  if (p.gap)
    pim->integrate(p.gyro, p.acc, p.dt_s, params_.imu_gap_gyro_noise_density, params_.imu_gap_acc_noise_density);
  else
    pim->integrate(p.gyro, p.acc, p.dt_s);
}

Estimator::Estimator(const EstimatorParams& params) : params_(params), smoother_(params.smoother) {
  throwIfInvalid("estimator parameters", params_.validate());
  kernel_ = RobustKernel::fromString(params_.range_robust_kernel, params_.range_robust_threshold);
  for (const auto& bs : params_.base_stations) bs_by_id_[bs.id] = bs.p_in_world;
}

void Estimator::initialize(const NavState& x0) {
  if (initialized_) throw std::logic_error("Estimator::initialize called twice");
  Values vals;
  FactorList fs;
  vals.insert(X(0), Variable::pose(x0.pose.R_world_body, x0.pose.p_body_in_world));
  vals.insert(V(0), Variable::vec3(x0.v_world));
  vals.insert(B(0), Variable::bias(x0.bias.head<3>(), x0.bias.tail<3>()));
  VecX sp(6), sb(6);
  sp << Vec3::Constant(params_.prior_rot_sigma_rad), Vec3::Constant(params_.prior_pos_sigma_m);
  sb << Vec3::Constant(params_.prior_bias_gyro_sigma), Vec3::Constant(params_.prior_bias_acc_sigma);
  fs.push_back(std::make_shared<PriorFactor>(X(0), vals.at(X(0)), sp));
  fs.push_back(std::make_shared<PriorFactor>(V(0), vals.at(V(0)), VecX::Constant(3, params_.prior_vel_sigma_mps)));
  fs.push_back(std::make_shared<PriorFactor>(B(0), vals.at(B(0)), sb));
  std::vector<Key> roots;
  for (const auto& kv : bs_by_id_) {
    vals.insert(L(kv.first), Variable::vec3(kv.second));
    fs.push_back(std::make_shared<PriorFactor>(L(kv.first), vals.at(L(kv.first)), VecX::Constant(3, params_.bs_prior_sigma_m)));
    roots.push_back(L(kv.first));
  }
  node_times_.push_back(x0.t_s);
  initialized_ = true;
  smoother_.update(fs, vals, roots);
  initial_ = x0;
  newest_ = x0;
}

FactorPtr Estimator::rangeFactor(size_t node, const RangeMeasurement& r) {
  auto f = std::make_shared<RangeFactor>(X(node), L(r.bs_id), r.range_m, r.sigma_m, params_.lever_arm_body_m);
  f->setRobustKernel(kernel_);
  attached_.push_back({node, r});
  return f;
}

std::vector<RangeMeasurement> Estimator::gate(const std::vector<RangeMeasurement>& ranges, const Pose3& Tk,
                                              const Preintegration& pim, size_t k) {
  if (!(params_.range_gate_sigmas > 0.0) || ranges.empty() || k == 0) return ranges;
  if (gate_open_left_ > 0) {  // reopened after a lock-out: every range until the estimate has caught up
    --gate_open_left_;
    return ranges;
  }
  // Predicted position covariance of node k: node k-1's marginal position and velocity covariances carried over
  // the interval (p_k = p_{k-1} + v_{k-1} T + R_{k-1} dp), plus the preintegrated position noise rotated into the
  // world frame, plus the attitude uncertainty moving the antenna (lever arm). Cross-covariances are left out: a
  // gate needs the scale of the prediction's uncertainty, not its exact shape.
  const MatX Px = smoother_.marginalCovariance(X(k - 1));  // tangent [dtheta_body, dp_world]
  const MatX Pv = smoother_.marginalCovariance(V(k - 1));
  const double T = pim.deltaT();
  const Mat3& R = newest_.pose.R_world_body;
  Mat3 P = Px.block<3, 3>(3, 3) + T * T * Pv.block<3, 3>(0, 0) + R * pim.covariance().block<3, 3>(6, 6) * R.transpose();
  const Mat3 Jl = -Tk.R_world_body * so3::hat(params_.lever_arm_body_m);
  P += Jl * Px.block<3, 3>(0, 0) * Jl.transpose();
  const Vec3 p_ant = Tk.p_body_in_world + Tk.R_world_body * params_.lever_arm_body_m;
  std::vector<RangeMeasurement> out;
  for (const auto& r : ranges) {
    const Vec3 d = p_ant - bs_by_id_.at(r.bs_id);
    const double dist = d.norm();
    const Vec3 u = dist > 0.0 ? Vec3(d / dist) : Vec3::UnitX();
    const double sigma = std::max(r.sigma_m, params_.range_sigma_floor_m);
    const double S = u.dot(P * u) + sigma * sigma;
    const double nu = r.range_m - dist;
    if (nu * nu <= params_.range_gate_sigmas * params_.range_gate_sigmas * S) out.push_back(r);
  }
  if (!out.empty()) {
    gate_closed_run_ = 0;
    gated_ += ranges.size() - out.size();
    return out;
  }
  if (++gate_closed_run_ < size_t(params_.range_gate_reopen_epochs)) {
    gated_ += ranges.size();
    return out;
  }
  gate_closed_run_ = 0;
  ++gate_reopened_;
  gate_open_left_ = size_t(params_.range_gate_reopen_epochs);
  return ranges;
}

NodeUpdate Estimator::addEpoch(const Epoch& e) {
  if (!initialized_) throw std::logic_error("Estimator::addEpoch before initialize");
  const size_t k = node_times_.size();
  if (e.index != k) throw std::logic_error("Estimator::addEpoch: epoch " + std::to_string(e.index) + ", expected " + std::to_string(k));
  const auto t_start = std::chrono::steady_clock::now();
  Preintegration pim(params_.imu);
  pim.reset(newest_.bias);
  for (const auto& p : e.imu) integratePiece(p, &pim);
  if (record_) intervals_.push_back(e.imu);
  node_times_.push_back(e.t_s);
  Pose3 Tk;
  Vec3 vk;
  pim.predict(newest_.pose, newest_.v_world, newest_.bias, &Tk, &vk);
  Values vals;
  vals.insert(X(k), Variable::pose(Tk.R_world_body, Tk.p_body_in_world));
  vals.insert(V(k), Variable::vec3(vk));
  vals.insert(B(k), Variable::bias(newest_.bias.head<3>(), newest_.bias.tail<3>()));
  // Late ranges first (ranges for existing nodes, added with this update), then the IMU and bias factors, then the
  // ranges of the new node.
  FactorList fs;
  for (const auto& kr : e.late) fs.push_back(rangeFactor(kr.first, kr.second));
  fs.push_back(std::make_shared<ImuFactor>(X(k - 1), V(k - 1), B(k - 1), X(k), V(k), pim));
  fs.push_back(std::make_shared<BiasRandomWalkFactor>(B(k - 1), B(k), params_.imu.gyro_random_walk,
                                                      params_.imu.acc_random_walk, pim.deltaT()));
  for (const auto& r : gate(e.ranges, Tk, pim, k)) fs.push_back(rangeFactor(k, r));

  NodeUpdate u;
  u.node = k;
  u.t_s = e.t_s;
  u.num_ranges = e.ranges.size();
  u.result = smoother_.update(fs, vals);
  const Variable xk = smoother_.estimate(X(k));
  newest_.t_s = e.t_s;
  newest_.pose = Pose3{xk.R, xk.x.head<3>()};
  newest_.v_world = smoother_.estimate(V(k)).x.head<3>();
  newest_.bias = smoother_.estimate(B(k)).x;
  u.newest = newest_;
  u.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_start).count();
  return u;
}

std::vector<NavState> Estimator::smoothed() const {
  std::vector<NavState> out;
  if (!initialized_) return out;
  const Values est = smoother_.estimate();
  for (size_t i = 0; i < node_times_.size(); ++i) {
    NavState s;
    s.t_s = node_times_[i];
    s.pose = est.pose(X(i));
    s.v_world = est.vec3(V(i));
    s.bias = est.bias(B(i));
    out.push_back(s);
  }
  return out;
}

std::optional<NavState> Estimator::propagated(const std::vector<ImuPiece>& since_newest) const {
  if (!initialized_) return std::nullopt;
  NavState s = newest_;
  if (since_newest.empty()) return s;
  Preintegration pim(params_.imu);
  pim.reset(newest_.bias);
  for (const auto& p : since_newest) {
    integratePiece(p, &pim);
    s.t_s += p.dt_s;
  }
  pim.predict(newest_.pose, newest_.v_world, newest_.bias, &s.pose, &s.v_world);
  return s;
}

MatX Estimator::newestPoseCovariance() const {
  if (!initialized_) return MatX();
  return smoother_.marginalCovariance(X(node_times_.size() - 1));
}

MatX Estimator::newestPoseVelocityCovariance() const {
  if (!initialized_) return MatX();
  const size_t k = node_times_.size() - 1;
  return smoother_.jointMarginalCovariance({X(k), V(k)});
}

}  // namespace pipeline
}  // namespace til
