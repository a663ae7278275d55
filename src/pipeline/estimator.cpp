#include "toa_imu_localization/pipeline/estimator.h"

#include <chrono>
#include <cmath>
#include <sstream>

#include "toa_imu_localization/backend/imu_factor.h"
#include "toa_imu_localization/backend/prior_factors.h"
#include "toa_imu_localization/backend/range_factor.h"
#include "toa_imu_localization/common/input_checks.h"

namespace til {
namespace pipeline {

using namespace backend;

std::vector<std::string> EstimatorParams::validate() const {
  std::vector<std::string> p = imu.validate();
  for (const auto& s : smoother.validate()) p.push_back(s);
  auto positive = [&](double v, const char* name) {
    if (!(v > 0.0) || !std::isfinite(v)) p.push_back(std::string(name) + " must be positive and finite");
  };
  positive(node_rate_hz, "node_rate_hz");
  positive(prior_rot_sigma_rad, "prior_rot_sigma_rad");
  positive(prior_pos_sigma_m, "prior_pos_sigma_m");
  positive(prior_vel_sigma_mps, "prior_vel_sigma_mps");
  positive(prior_bias_gyro_sigma, "prior_bias_gyro_sigma");
  positive(prior_bias_acc_sigma, "prior_bias_acc_sigma");
  positive(bs_prior_sigma_m, "bs_prior_sigma_m");
  positive(range_time_tolerance_s, "range_time_tolerance_s");
  positive(range_sigma_floor_m, "range_sigma_floor_m");
  positive(max_range_m, "max_range_m");
  positive(max_imu_gap_s, "max_imu_gap_s");
  positive(range_robust_threshold, "range_robust_threshold");
  try {
    RobustKernel::fromString(range_robust_kernel, range_robust_threshold);
  } catch (const std::exception& e) {
    p.push_back(std::string("range_robust_kernel: ") + e.what());
  }
  if (!lever_arm_body_m.allFinite()) p.push_back("lever_arm_body_m must be finite");
  if (base_stations.empty()) p.push_back("base_stations must not be empty");
  std::map<int, int> seen;
  for (const auto& bs : base_stations) {
    if (++seen[bs.id] > 1) p.push_back("base station id " + std::to_string(bs.id) + " appears twice");
    if (!bs.p_in_world.allFinite()) p.push_back("base station " + std::to_string(bs.id) + " position is not finite");
  }
  if (range_time_tolerance_s >= 0.5 / node_rate_hz) p.push_back("range_time_tolerance_s must be below half the node period");
  return p;
}

Estimator::Estimator(const EstimatorParams& params)
    : params_(params), smoother_(params.smoother), pim_(params.imu) {
  const auto problems = params_.validate();
  if (!problems.empty()) {
    std::string msg = "invalid estimator parameters:";
    for (const auto& s : problems) msg += "\n  - " + s;
    throw std::invalid_argument(msg);
  }
  kernel_ = RobustKernel::fromString(params_.range_robust_kernel, params_.range_robust_threshold);
  for (const auto& bs : params_.base_stations) bs_by_id_[bs.id] = bs.p_in_world;
}

void Estimator::reject(const std::string& reason, const std::string& detail) {
  if (rejected_.add(reason) && warn_) {
    std::ostringstream os;
    os << "rejected input (" << reason << ", " << rejected_.count(reason) << " so far): " << detail;
    warn_(os.str());
  }
}

void Estimator::initialize(const NavState& x0) {
  if (initialized_) throw std::logic_error("Estimator::initialize called twice");
  t0_ = x0.t_s;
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
  node_times_.push_back(t0_);
  initialized_ = true;
  for (auto& f : takeRangeFactorsFor(0, t0_)) fs.push_back(f);
  smoother_.update(fs, vals, roots);
  initial_ = x0;
  newest_ = x0;
  pim_.reset(x0.bias);
  cursor_ = t0_;
  if (last_imu_ && last_imu_->t_s > t0_) cursor_ = last_imu_->t_s;
}

void Estimator::integrateSpan(const ImuSample& s, double t_from, double t_to) {
  const double dt = t_to - t_from;
  if (dt <= 0.0) return;
  pim_.integrate(s.gyro_radps, s.acc_mps2, dt);
  if (record_) current_interval_.push_back({dt, s.gyro_radps, s.acc_mps2});
}

std::vector<NodeUpdate> Estimator::addImu(const ImuSample& s) {
  std::vector<NodeUpdate> out;
  std::string detail;
  if (const char* why = imuRejection(s, last_imu_, &detail)) {
    reject(why, detail);
    return out;
  }
  if (!initialized_ || !last_imu_) {
    last_imu_ = s;
    if (initialized_) cursor_ = std::max(cursor_, s.t_s);
    return out;
  }
  if (s.t_s - last_imu_->t_s > params_.max_imu_gap_s) {
    // Nothing better than holding the last sample is known over a gap; it is bridged, counted and reported.
    rejected_.add("imu_gap");
    if (warn_ && rejected_.count("imu_gap") <= 5)
      warn_("IMU gap of " + std::to_string(s.t_s - last_imu_->t_s) + " s before t=" + std::to_string(s.t_s) +
            " (bridged by holding the last sample)");
  }
  const double period = 1.0 / params_.node_rate_hz;
  for (;;) {
    const double t_next = t0_ + double(node_times_.size()) * period;
    if (t_next > s.t_s) break;
    integrateSpan(*last_imu_, cursor_, t_next);
    cursor_ = t_next;
    out.push_back(createNode(t_next));
  }
  integrateSpan(*last_imu_, cursor_, s.t_s);
  cursor_ = s.t_s;
  last_imu_ = s;
  return out;
}

FactorList Estimator::takeRangeFactorsFor(size_t node, double t) {
  FactorList fs;
  while (!pending_.empty() && pending_.front().t_s <= t + params_.range_time_tolerance_s) {
    const RangeMeasurement r = pending_.front();
    pending_.pop_front();
    auto f = std::make_shared<RangeFactor>(X(node), L(r.bs_id), r.range_m, r.sigma_m, params_.lever_arm_body_m);
    f->setRobustKernel(kernel_);
    fs.push_back(f);
    attached_.push_back({node, r});
  }
  return fs;
}

NodeUpdate Estimator::createNode(double t) {
  const auto t_start = std::chrono::steady_clock::now();
  const size_t k = node_times_.size();
  node_times_.push_back(t);
  Pose3 Tk;
  Vec3 vk;
  pim_.predict(newest_.pose, newest_.v_world, newest_.bias, &Tk, &vk);
  Values vals;
  vals.insert(X(k), Variable::pose(Tk.R_world_body, Tk.p_body_in_world));
  vals.insert(V(k), Variable::vec3(vk));
  vals.insert(B(k), Variable::bias(newest_.bias.head<3>(), newest_.bias.tail<3>()));
  FactorList fs = late_factors_;
  late_factors_.clear();
  fs.push_back(std::make_shared<ImuFactor>(X(k - 1), V(k - 1), B(k - 1), X(k), V(k), pim_));
  fs.push_back(std::make_shared<BiasRandomWalkFactor>(B(k - 1), B(k), params_.imu.gyro_random_walk,
                                                      params_.imu.acc_random_walk, pim_.deltaT()));
  const size_t before = attached_.size();
  for (auto& f : takeRangeFactorsFor(k, t)) fs.push_back(f);

  NodeUpdate u;
  u.node = k;
  u.t_s = t;
  u.num_ranges = attached_.size() - before;
  u.result = smoother_.update(fs, vals);
  const Variable xk = smoother_.estimate(X(k));
  newest_.t_s = t;
  newest_.pose = Pose3{xk.R, xk.x.head<3>()};
  newest_.v_world = smoother_.estimate(V(k)).x.head<3>();
  newest_.bias = smoother_.estimate(B(k)).x;
  u.newest = newest_;
  pim_.reset(newest_.bias);
  if (record_) {
    intervals_.push_back(std::move(current_interval_));
    current_interval_.clear();
  }
  u.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_start).count();
  return u;
}

bool Estimator::addRange(const RangeMeasurement& r0) {
  RangeMeasurement r = r0;
  RangeCheck check;
  check.stations = &bs_by_id_;
  check.max_range_m = params_.max_range_m;
  check.tolerance_s = params_.range_time_tolerance_s;
  check.period_s = 1.0 / params_.node_rate_hz;
  check.have_imu = bool(last_imu_);
  check.initialized = initialized_;
  check.t0_s = t0_;
  std::string detail;
  double kf = 0.0;
  if (const char* why = rangeRejection(r, check, &detail, &kf)) return reject(why, detail), false;
  if (!(r.sigma_m >= params_.range_sigma_floor_m)) r.sigma_m = params_.range_sigma_floor_m;
  const size_t k = size_t(kf);
  if (k < node_times_.size()) {
    auto f = std::make_shared<RangeFactor>(X(k), L(r.bs_id), r.range_m, r.sigma_m, params_.lever_arm_body_m);
    f->setRobustKernel(kernel_);
    late_factors_.push_back(f);
    attached_.push_back({k, r});
    return true;
  }
  // Keep pending ranges sorted by time (they normally arrive in order).
  auto it = pending_.end();
  while (it != pending_.begin() && (it - 1)->t_s > r.t_s) --it;
  pending_.insert(it, r);
  return true;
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

std::optional<NavState> Estimator::propagated() const {
  if (!initialized_) return std::nullopt;
  NavState s = newest_;
  if (pim_.numSamples() > 0) {
    pim_.predict(newest_.pose, newest_.v_world, newest_.bias, &s.pose, &s.v_world);
    s.t_s = cursor_;
  }
  return s;
}

MatX Estimator::newestPoseCovariance() const {
  if (!initialized_) return MatX();
  return smoother_.marginalCovariance(X(node_times_.size() - 1));
}

}  // namespace pipeline
}  // namespace til
