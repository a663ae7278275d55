#include "toa_imu_localization/estimation/estimator.h"

#include <chrono>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "toa_imu_localization/backend/height_factor.h"
#include "toa_imu_localization/backend/imu_factor.h"
#include "toa_imu_localization/backend/prior_factors.h"
#include "toa_imu_localization/backend/range_error_factors.h"
#include "toa_imu_localization/backend/range_factor.h"
#include "toa_imu_localization/estimation/epoch_filter.h"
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
  if (!(smoother_window_s >= 0.0) || !std::isfinite(smoother_window_s))
    p.push_back("smoother_window_s must be >= 0 and finite (0: the full smoother)");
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
  if (!(range_mixture_nlos_weight > 0.0 && range_mixture_nlos_weight < 1.0))
    p.push_back("range_mixture_nlos_weight must be in (0, 1)");
  if (!(range_mixture_nlos_scale > 1.0) || !std::isfinite(range_mixture_nlos_scale))
    p.push_back("range_mixture_nlos_scale must be > 1 and finite");
  if (!(range_mixture_nlos_mean_m >= 0.0) || !std::isfinite(range_mixture_nlos_mean_m))
    p.push_back("range_mixture_nlos_mean_m must be >= 0 and finite");
  try {
    RobustKernel::fromString(range_robust_kernel, range_robust_threshold);  // the name; mixture values above
  } catch (const std::exception& e) {
    p.push_back(std::string("range_robust_kernel: ") + e.what());
  }
  if (!lever_arm_body_m.allFinite()) p.push_back("lever_arm_body_m must be finite");
  if (range_bias_model != "none" && range_bias_model != "common" && range_bias_model != "constant" &&
      range_bias_model != "random_walk" && range_bias_model != "gauss_markov")
    p.push_back("range_bias_model '" + range_bias_model +
                "' is not one of none, common, constant, random_walk, gauss_markov");
  positive(range_bias_sigma_m, "range_bias_sigma_m");
  positive(range_bias_walk, "range_bias_walk");
  positive(range_bias_tau_s, "range_bias_tau_s");
  if (!(range_bias_mean_sigma_m >= 0.0) || !std::isfinite(range_bias_mean_sigma_m))
    p.push_back("range_bias_mean_sigma_m must be >= 0 and finite (0: no mean constraint)");
  if (range_bias_model != "none")
    for (const auto& bs : base_stations)
      if (bs.id < 0 || std::uint64_t(bs.id) >= kMaxBiasBsId)
        p.push_back("range bias states need base station ids below " + std::to_string(kMaxBiasBsId) + " (id " +
                    std::to_string(bs.id) + ")");
  if (clock_model != "none" && clock_model != "two_state")
    p.push_back("clock_model '" + clock_model + "' is not one of none, two_state");
  positive(clock_offset_psd, "clock_offset_psd");
  positive(clock_drift_psd, "clock_drift_psd");
  positive(clock_prior_offset_sigma_m, "clock_prior_offset_sigma_m");
  positive(clock_prior_drift_sigma_mps, "clock_prior_drift_sigma_mps");
  for (const auto& kv : bs_position_sigma_m) positive(kv.second, "position_sigma_m of base station");
  if (!(imu_noise_max_scale >= 1.0) || !std::isfinite(imu_noise_max_scale)) p.push_back("imu_noise_max_scale must be >= 1 and finite");
  positive(imu_noise_window_s, "imu_noise_window_s");
  if (!(max_height_range_m >= 0.0) || !std::isfinite(max_height_range_m)) p.push_back("max_height_range_m must be >= 0 and finite");
  positive(height_sigma_m, "height_sigma_m");
  positive(height_robust_threshold, "height_robust_threshold");
  positive(floor_prior_sigma_m, "floor_prior_sigma_m");
  if (imu_noise_adaptation && !(range_gate_sigmas > 0.0))
    p.push_back("imu_noise_adaptation needs the innovation gate (range_gate_sigmas > 0)");
  return p;
}

void EstimatorParams::setStations(const std::vector<StationConfig>& stations) {
  base_stations = positionsOf(stations);
  bs_position_sigma_m.clear();
  for (const auto& s : stations) {
    if (s.position_sigma_m) bs_position_sigma_m[s.bs.id] = *s.position_sigma_m;
  }
}

ParamTable EstimatorParams::table() {
  ParamTable t = baseline::imuNoiseTable(&imu);
  t.add("integration_sigma", &imu.integration_sigma).add("relinearize_threshold", &smoother.relinearize_threshold);
  t.add("relinearize_skip", &smoother.relinearize_skip).add("wildfire_threshold", &smoother.wildfire_threshold);
  t.add("node_rate_hz", &node_rate_hz).add("prior_rot_sigma_rad", &prior_rot_sigma_rad);
  t.add("prior_pos_sigma_m", &prior_pos_sigma_m).add("prior_vel_sigma_mps", &prior_vel_sigma_mps);
  t.add("prior_bias_gyro_sigma", &prior_bias_gyro_sigma).add("prior_bias_acc_sigma", &prior_bias_acc_sigma);
  t.add("bs_prior_sigma_m", &bs_prior_sigma_m).add("fixed_stations", &fixed_stations);
  t.add("range_time_tolerance_s", &range_time_tolerance_s);
  t.add("range_sigma_floor_m", &range_sigma_floor_m).add("max_range_m", &max_range_m);
  t.add("max_imu_gap_s", &max_imu_gap_s).add("range_robust_kernel", &range_robust_kernel);
  t.add("range_robust_threshold", &range_robust_threshold).add("lever_arm_body_m", &lever_arm_body_m);
  t.add("imu_gap_gyro_noise_density", &imu_gap_gyro_noise_density);
  t.add("range_mixture_nlos_weight", &range_mixture_nlos_weight);
  t.add("range_mixture_nlos_scale", &range_mixture_nlos_scale);
  t.add("range_mixture_nlos_mean_m", &range_mixture_nlos_mean_m);
  t.add("range_gate_sigmas", &range_gate_sigmas).add("range_gate_reopen_epochs", &range_gate_reopen_epochs);
  t.add("imu_gap_acc_noise_density", &imu_gap_acc_noise_density);
  t.add("relinearize_max_depth", &smoother.relinearize_max_depth);
  t.add("relinearize_deep_factor", &smoother.relinearize_deep_factor);
  t.add("relinearize_max_reach", &smoother.relinearize_max_reach);
  t.add("backsubstitute_max_groups", &smoother.backsubstitute_max_groups);
  t.add("refine_frontal_budget_mb", &smoother.refine_frontal_budget_mb);
  t.add("refine_cost_tolerance", &smoother.refine_cost_tolerance);
  t.add("root_relinearize_per_factor", &smoother.root_relinearize_per_factor);
  t.add("smoother_window_s", &smoother_window_s).add("keep_history", &keep_history);
  t.add("marginalize_max_groups", &smoother.marginalize_max_groups);
  t.add("search_full_smoother", &search_full_smoother);
  t.add("refine_history", &refine_history);
  t.add("range_bias_model", &range_bias_model).add("range_bias_sigma_m", &range_bias_sigma_m);
  t.add("range_bias_walk", &range_bias_walk).add("range_bias_tau_s", &range_bias_tau_s);
  t.add("range_bias_mean_sigma_m", &range_bias_mean_sigma_m);
  t.add("clock_model", &clock_model).add("clock_offset_psd", &clock_offset_psd);
  t.add("clock_drift_psd", &clock_drift_psd).add("clock_prior_offset_sigma_m", &clock_prior_offset_sigma_m);
  t.add("clock_prior_drift_sigma_mps", &clock_prior_drift_sigma_mps);
  t.add("imu_noise_adaptation", &imu_noise_adaptation).add("imu_noise_max_scale", &imu_noise_max_scale);
  t.add("imu_noise_window_s", &imu_noise_window_s).add("imu_noise_adapt_gyro", &imu_noise_adapt_gyro);
  t.add("max_height_range_m", &max_height_range_m).add("height_sigma_m", &height_sigma_m);
  t.add("height_robust_threshold", &height_robust_threshold).add("floor_prior_sigma_m", &floor_prior_sigma_m);
  return t;
}

RobustKernel EstimatorParams::rangeKernel() const {
  return RobustKernel::fromString(range_robust_kernel, range_robust_threshold, range_mixture_nlos_weight,
                                  range_mixture_nlos_scale, range_mixture_nlos_mean_m);
}

EpochGridParams EstimatorParams::grid() const {
  MeasurementTypeSet types = kRangeTypes | measurementTypeBit(MeasurementType::kTdoa);
  if (clock_model != "none") types |= measurementTypeBit(MeasurementType::kPseudorange);
  EpochGridParams g{node_rate_hz, range_time_tolerance_s, range_sigma_floor_m, max_range_m, max_imu_gap_s, base_stations, types};
  g.lever_arm_body_m = lever_arm_body_m;
  g.max_height_range_m = max_height_range_m;
  return g;
}

void Estimator::retune(const EstimatorParams& p) {
  EstimatorParams next = params_;
  next.range_robust_kernel = p.range_robust_kernel;
  next.range_robust_threshold = p.range_robust_threshold;
  next.range_mixture_nlos_weight = p.range_mixture_nlos_weight;
  next.range_mixture_nlos_scale = p.range_mixture_nlos_scale;
  next.range_mixture_nlos_mean_m = p.range_mixture_nlos_mean_m;
  next.range_gate_sigmas = p.range_gate_sigmas;
  next.smoother.relinearize_threshold = p.smoother.relinearize_threshold;
  throwIfInvalid("estimator parameters", next.validate());
  const RobustKernel kernel = next.rangeKernel();
  backend::SmootherParams sp = next.smootherParams();  // valid: checked by next.validate() above (the window stays)
  smoother_.setParams(searchingParams(sp));
  kernel_ = kernel;
  params_ = next;
}

backend::SmootherParams Estimator::searchingParams(backend::SmootherParams sp) const {
  if (!searching_) return sp;
  sp.relinearize_max_reach = 0;
  if (params_.search_full_smoother) sp.window_groups = 0;
  return sp;
}

void Estimator::setSearching(bool searching) {
  searching_ = searching;
  smoother_.setParams(searchingParams(params_.smootherParams()));
}

void Estimator::integratePiece(const ImuPiece& p, Preintegration* pim) const {
  if (p.gap)
    pim->integrate(p.gyro, p.acc, p.dt_s, params_.imu_gap_gyro_noise_density, params_.imu_gap_acc_noise_density);
  else
    pim->integrate(p.gyro, p.acc, p.dt_s);
}

backend::SmootherParams EstimatorParams::smootherParams() const {
  backend::SmootherParams sp = smoother;
  if (smoother_window_s > 0.0 && std::isfinite(smoother_window_s))
    sp.window_groups = std::max(2, int(std::ceil(smoother_window_s * node_rate_hz)));  // one group per node
  return sp;
}

Estimator::Estimator(const EstimatorParams& params) : params_(params), smoother_(params.smootherParams()) {
  throwIfInvalid("estimator parameters", params_.validate());
  kernel_ = params_.rangeKernel();
  height_kernel_ = RobustKernel::fromString("cauchy", params_.height_robust_threshold);
  for (const auto& bs : params_.base_stations) bs_by_id_[bs.id] = bs.p_in_world;
  for (const auto& kv : params_.bs_position_sigma_m)
    if (bs_by_id_.count(kv.first)) bs_calibrated_[kv.first] = bs_by_id_.at(kv.first);
  const std::string& m = params_.range_bias_model;
  bias_model_ = m == "common"        ? BiasModel::kCommon
                : m == "constant"    ? BiasModel::kConstant
                : m == "random_walk" ? BiasModel::kRandomWalk
                : m == "gauss_markov" ? BiasModel::kGaussMarkov
                                      : BiasModel::kNone;
  clock_on_ = params_.clock_model == "two_state";
}

Key Estimator::biasKey(size_t node, int bs_id) const {
  // common: one offset for every station (key RB(0, 0); station ids start at 1).
  if (bias_model_ == BiasModel::kCommon) return RB(0, 0);
  return RB(bias_model_ == BiasModel::kConstant ? 0 : node, std::uint64_t(bs_id));
}

void Estimator::initialize(const NavState& x0) {
  InitialSigmas s;
  s.rot_rad = Vec3::Constant(params_.prior_rot_sigma_rad);
  s.pos_m = Vec3::Constant(params_.prior_pos_sigma_m);
  s.vel_mps = params_.prior_vel_sigma_mps;
  initialize(x0, s);
}

void Estimator::initialize(const NavState& x0, const InitialSigmas& sig) {
  if (initialized_) throw std::logic_error("Estimator::initialize called twice");
  if (!(sig.rot_rad.minCoeff() > 0.0) || !(sig.pos_m.minCoeff() > 0.0) || !(sig.vel_mps > 0.0) ||
      !sig.rot_rad.allFinite() || !sig.pos_m.allFinite() || !std::isfinite(sig.vel_mps) ||
      !(sig.gyro_bias_radps >= 0.0) || !std::isfinite(sig.gyro_bias_radps))
    throw std::invalid_argument("Estimator::initialize: initial sigmas must be positive and finite (the gyro bias's: 0 or positive)");
  Values vals;
  FactorList fs;
  vals.insert(X(0), Variable::pose(x0.pose.R_world_body, x0.pose.p_body_in_world));
  vals.insert(V(0), Variable::vec3(x0.v_world));
  vals.insert(B(0), Variable::bias(x0.bias.head<3>(), x0.bias.tail<3>()));
  VecX sp(6), sb(6);
  sp << sig.rot_rad, sig.pos_m;
  const double gyro_bias_sigma = sig.gyro_bias_radps > 0.0 ? sig.gyro_bias_radps : params_.prior_bias_gyro_sigma;
  sb << Vec3::Constant(gyro_bias_sigma), Vec3::Constant(params_.prior_bias_acc_sigma);
  fs.push_back(std::make_shared<PriorFactor>(X(0), vals.at(X(0)), sp));
  fs.push_back(std::make_shared<PriorFactor>(V(0), vals.at(V(0)), VecX::Constant(3, sig.vel_mps)));
  fs.push_back(std::make_shared<PriorFactor>(B(0), vals.at(B(0)), sb));
  std::vector<Key> roots;
  for (const auto& kv : bs_by_id_) {
    if (!stationIsVariable(kv.first)) continue;
    vals.insert(L(kv.first), Variable::vec3(kv.second));
    const auto sig = params_.bs_position_sigma_m.find(kv.first);
    const double s = sig == params_.bs_position_sigma_m.end() ? params_.bs_prior_sigma_m : sig->second;
    fs.push_back(std::make_shared<PriorFactor>(L(kv.first), vals.at(L(kv.first)), VecX::Constant(3, s)));
    roots.push_back(L(kv.first));
  }
  // Range biases: a prior on each BS's first bias; a constant bias is a long-lived (root) variable like L.
  if (bias_model_ != BiasModel::kNone)
    for (const auto& kv : bs_by_id_) {
      const Key b = biasKey(0, kv.first);
      bias_newest_[kv.first] = 0.0;
      if (vals.exists(b)) continue;  // common: the one offset, shared
      vals.insert(b, Variable::scalar(0.0));  // ranges arrive corrected by range_bias_m
      fs.push_back(std::make_shared<PriorFactor>(b, vals.at(b), VecX::Constant(1, params_.range_bias_sigma_m)));
      if (bias_model_ == BiasModel::kConstant || bias_model_ == BiasModel::kCommon) roots.push_back(b);
    }
  if (bias_model_ != BiasModel::kNone && bias_model_ != BiasModel::kCommon) addBiasMeanFactor(0, &fs);
  if (clock_on_) {
    vals.insert(C(0), Variable::clock(0.0, 0.0));
    VecX sc(2);
    sc << params_.clock_prior_offset_sigma_m, params_.clock_prior_drift_sigma_mps;
    fs.push_back(std::make_shared<PriorFactor>(C(0), vals.at(C(0)), sc));
  }
  node_times_.push_back(x0.t_s);
  initialized_ = true;
  smoother_.update(fs, vals, roots);
  keepHistory(fs, vals, roots);  // after the update: one the smoother refused (it throws) is not part of the flight
  initial_ = x0;
  newest_ = x0;
}

FactorPtr Estimator::rangeFactor(size_t node, const RangeMeasurement& r) {
  std::shared_ptr<Factor> f;
  const bool biased = bias_model_ != BiasModel::kNone;
  const auto bias = [&](int id) { return biased ? std::optional<Key>(biasKey(node, id)) : std::nullopt; };
  const auto station = [&](int id) {
    return stationIsVariable(id) ? StationRef::variable(L(id)) : StationRef::fixed(bs_by_id_.at(id));
  };
  // A common offset cancels in a range difference: no bias keys on a TDOA then.
  const auto tdoaBias = [&](int id) { return bias_model_ == BiasModel::kCommon ? std::nullopt : bias(id); };
  switch (r.type) {
    case MeasurementType::kToa:
    case MeasurementType::kRtt:
      f = std::make_shared<RangeFactor>(X(node), station(r.bs_id), r.range_m, r.sigma_m, params_.lever_arm_body_m, bias(r.bs_id));
      break;
    case MeasurementType::kPseudorange:
      // The sequencer admits pseudoranges only with a clock model (grid().accepted_types).
      if (!clock_on_) throw std::invalid_argument("a pseudorange needs a clock model (clock_model: two_state)");
      f = std::make_shared<RangeFactor>(X(node), station(r.bs_id), r.range_m, r.sigma_m, params_.lever_arm_body_m,
                                        bias(r.bs_id), C(node));
      break;
    case MeasurementType::kTdoa:
      f = std::make_shared<TdoaFactor>(X(node), station(r.bs_id), station(r.ref_bs_id), r.range_m, r.sigma_m,
                                       params_.lever_arm_body_m, tdoaBias(r.bs_id), tdoaBias(r.ref_bs_id));
      break;
  }
  f->setRobustKernel(kernel_);
  Attached a;
  a.node = node;
  a.live_from = first_live_;
  a.meas = r;
  a.factor = f;
  attached_.push_back(std::move(a));
  ++ranges_attached_;
  return f;
}

const Vec3& Estimator::stationPosition(int bs_id) const {
  const auto it = bs_calibrated_.find(bs_id);
  return it != bs_calibrated_.end() ? it->second : bs_by_id_.at(bs_id);
}

double Estimator::predictMeasurement(const RangeMeasurement& r, const Vec3& p_ant, Vec3* grad) const {
  auto dist = [&](int id, Vec3* u) {
    const Vec3 d = p_ant - stationPosition(id);
    const double n = d.norm();
    *u = n > 0.0 ? Vec3(d / n) : Vec3::UnitX();
    return n;
  };
  auto bias = [&](int id) {
    auto it = bias_newest_.find(id);
    return it == bias_newest_.end() ? 0.0 : it->second;
  };
  double h = dist(r.bs_id, grad) + bias(r.bs_id);
  if (r.type == MeasurementType::kTdoa) {
    Vec3 ur;
    h -= dist(r.ref_bs_id, &ur) + bias(r.ref_bs_id);
    *grad -= ur;
  } else if (r.type == MeasurementType::kPseudorange) {
    h += clock_pred_;
  }
  return h;
}

std::vector<RangeMeasurement> Estimator::gate(const std::vector<RangeMeasurement>& ranges, const Pose3& Tk,
                                              const Preintegration& pim, size_t k,
                                              std::vector<RangeMeasurement>* left_out) {
  innovations_.clear();
  if (!(params_.range_gate_sigmas > 0.0) || ranges.empty() || k == 0) return ranges;
  // Predicted position covariance of node k: node k-1's marginal position and velocity covariances carried over
  // the interval (p_k = p_{k-1} + v_{k-1} T + R_{k-1} dp), plus the preintegrated position noise rotated into the
  // world frame, plus the attitude uncertainty moving the antenna (lever arm). Cross-covariances are left out: a
  // gate needs the scale of the prediction's uncertainty, not its exact shape.
  // One walk of the tree for both (they share the path to the root): [pose (dtheta_body, dp_world) | velocity].
  const MatX Pxv = smoother_.jointMarginalCovariance({X(k - 1), V(k - 1)});
  const MatX Px = Pxv.topLeftCorner(6, 6);
  const MatX Pv = Pxv.block(6, 6, 3, 3);
  const double T = pim.deltaT();
  const Mat3& R = newest_.pose.R_world_body;
  Mat3 P = Px.block<3, 3>(3, 3) + T * T * Pv.block<3, 3>(0, 0) + R * pim.covariance().block<3, 3>(6, 6) * R.transpose();
  const Mat3 Jl = -Tk.R_world_body * so3::hat(params_.lever_arm_body_m);
  P += Jl * Px.block<3, 3>(0, 0) * Jl.transpose();
  const Vec3 p_ant = Tk.p_body_in_world + Tk.R_world_body * params_.lever_arm_body_m;
  // A pseudorange's prediction also carries the clock offset's uncertainty: node k-1's clock marginal carried
  // over the interval (Phi P Phi^T + Q, range_error_factors.h); no gate on pseudoranges before the clock is known.
  double clock_var = 0.0;
  bool any_pseudorange = false;
  for (const auto& r : ranges) any_pseudorange |= r.type == MeasurementType::kPseudorange;
  if (clock_on_ && any_pseudorange && clock_informed_) {
    const MatX Pc = smoother_.marginalCovariance(C(k - 1));
    Eigen::Matrix2d Phi;
    Phi << 1.0, T, 0.0, 1.0;
    clock_var = (Phi * Pc * Phi.transpose() + ClockFactor::processNoise(params_.clock_offset_psd, params_.clock_drift_psd, T))(0, 0);
  }
  // A station with position_sigma_m is uncertain too: its marginal covariance P_bs adds u^T P_bs u (u the line of
  // sight; for a TDOA, of both stations). The stations with the default tight prior add nothing measurable.
  std::map<int, Mat3> P_bs;
  auto stationVar = [&](int id) {
    if (!bs_calibrated_.count(id)) return 0.0;
    auto it = P_bs.find(id);
    if (it == P_bs.end()) it = P_bs.emplace(id, Mat3(smoother_.marginalCovariance(L(id)))).first;
    const Vec3 d = p_ant - stationPosition(id);
    const double n = d.norm();
    return n > 0.0 ? d.dot(it->second * d) / (n * n) : it->second.trace();
  };
  // The normalised innovation of every range (the integrity monitor's input, estimation/integrity.h), then the gate.
  std::vector<bool> pass(ranges.size(), true);
  for (size_t i = 0; i < ranges.size(); ++i) {
    const RangeMeasurement& r = ranges[i];
    if (r.type == MeasurementType::kPseudorange && !clock_informed_) continue;  // no prediction yet
    Vec3 g;
    const double h = predictMeasurement(r, p_ant, &g);
    const double sigma = std::max(r.sigma_m, params_.range_sigma_floor_m);
    double S = g.dot(P * g) + sigma * sigma;
    if (r.type == MeasurementType::kPseudorange) S += clock_var;
    S += stationVar(r.bs_id);
    if (r.type == MeasurementType::kTdoa) S += stationVar(r.ref_bs_id);
    const double nu = r.range_m - h;
    pass[i] = nu * nu <= params_.range_gate_sigmas * params_.range_gate_sigmas * S;
    innovations_.push_back({r.bs_id, r.type == MeasurementType::kTdoa ? r.ref_bs_id : 0, nu / std::sqrt(S), pass[i]});
  }
  auto allUsed = [&] {
    for (auto& in : innovations_) in.used = true;
    return ranges;
  };
  if (gate_open_left_ > 0) {  // reopened after a lock-out: every range until the estimate has caught up
    --gate_open_left_;
    return allUsed();
  }
  std::vector<RangeMeasurement> out;
  for (size_t i = 0; i < ranges.size(); ++i) (pass[i] ? out : *left_out).push_back(ranges[i]);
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
  left_out->clear();
  return allUsed();
}

NodeUpdate Estimator::addEpoch(const Epoch& e) {
  if (!initialized_) throw std::logic_error("Estimator::addEpoch before initialize");
  const size_t k = numNodes();
  if (e.index != k) throw std::logic_error("Estimator::addEpoch: epoch " + std::to_string(e.index) + ", expected " + std::to_string(k));
  const auto t_start = std::chrono::steady_clock::now();
  ImuNoiseParams imu = params_.imu;
  imu.acc_noise_density *= imu_scale_;
  if (params_.imu_noise_adapt_gyro) imu.gyro_noise_density *= imu_scale_;
  Preintegration pim(imu);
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
  const size_t first_new_range = attached_.size();
  for (const auto& kr : e.late) {
    if (kr.first < first_live_) {  // its node has left the bounded window
      ++late_too_old_;
      continue;
    }
    fs.push_back(rangeFactor(kr.first, kr.second));
  }
  fs.push_back(std::make_shared<ImuFactor>(X(k - 1), V(k - 1), B(k - 1), X(k), V(k), pim));
  fs.push_back(std::make_shared<BiasRandomWalkFactor>(B(k - 1), B(k), params_.imu.gyro_random_walk,
                                                      params_.imu.acc_random_walk, pim.deltaT()));
  addRangeErrorStates(k, pim.deltaT(), e.ranges, Tk, &vals, &fs);
  std::vector<RangeMeasurement> left_out;
  for (const auto& r : gate(e.ranges, Tk, pim, k, &left_out)) fs.push_back(rangeFactor(k, r));
  if (params_.keep_history || !bounded())
    for (const auto& r : left_out) gated_ranges_.push_back({k, r});
  if (params_.imu_noise_adaptation) adaptImuNoise(e.t_s, pim.deltaT());
  std::vector<Key> new_roots;
  if (params_.max_height_range_m > 0.0) {
    std::vector<std::pair<size_t, HeightMeasurement>> hs = e.late_heights;
    for (const auto& h : e.heights) hs.push_back({k, h});
    addHeights(hs, Tk, &vals, &fs, &new_roots);
  }

  NodeUpdate u;
  u.node = k;
  u.t_s = e.t_s;
  u.num_ranges = e.ranges.size();
  u.innovations = innovations_;
  refined_history_.reset();
  u.result = smoother_.update(fs, vals, new_roots);
  keepHistory(fs, vals, new_roots);
  const Variable xk = smoother_.estimate(X(k));
  newest_.t_s = e.t_s;
  newest_.pose = Pose3{xk.R, xk.x.head<3>()};
  newest_.v_world = smoother_.estimate(V(k)).x.head<3>();
  newest_.bias = smoother_.estimate(B(k)).x;
  readRangeErrorStates(k);
  for (auto& kv : bs_calibrated_) kv.second = smoother_.estimate(L(kv.first)).x.head<3>();
  u.newest = newest_;
  u.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_start).count();
  // The online NLOS decision of the ranges added now (outside the timed work: evaluation, not estimation). A late
  // range's node may have left the window in this very update: its estimate is then the one handed out.
  Values gone;
  for (const auto& kv : smoother_.marginalized()) gone.set(kv.first, kv.second);
  for (size_t i = first_new_range; i < attached_.size(); ++i) {
    const FactorPtr& f = attached_[i].factor;
    Values at;
    for (const Key key : f->keys()) at.insert(key, gone.exists(key) ? gone.at(key) : smoother_.estimate(key));
    attached_[i].flagged_online = f->downweighted(at);
  }
  archiveMarginalized();
  return u;
}

void Estimator::archiveMarginalized() {
  const auto& gone_list = smoother_.marginalized();
  if (gone_list.empty()) return;
  Values gone;
  std::vector<size_t> nodes;
  for (const auto& kv : gone_list) {
    gone.set(kv.first, kv.second);
    if (historyFactorsKept()) history_values_.set(kv.first, kv.second);
    if (symbolTag(kv.first) == 'x') nodes.push_back(size_t(symbolIndex(kv.first)));
  }
  std::sort(nodes.begin(), nodes.end());
  for (const size_t i : nodes) {
    NavState s;
    s.t_s = nodeTime(i);
    s.pose = gone.pose(X(i));
    s.v_world = gone.vec3(V(i));
    s.bias = gone.bias(B(i));
    if (params_.keep_history) {
      archive_.push_back(s);
      if (clock_on_) clock_archive_.push_back(gone.at(C(i)).x.head<2>());
    }
    if (on_marginalized_) on_marginalized_(s);
    first_live_ = std::max(first_live_, i + 1);
  }
  // The verdicts of the ranges whose node left, at the estimate it left with. A range is added to a live node, so
  // one added while the first live node was f is for a node >= f: the scan stops where every later one is live.
  for (Attached& a : attached_) {
    if (a.live_from >= first_live_) break;
    if (a.node >= first_live_ || !a.factor) continue;
    if (params_.keep_history) {
      Values at;
      for (const Key key : a.factor->keys()) at.insert(key, gone.exists(key) ? gone.at(key) : smoother_.estimate(key));
      verdict_archive_.push_back(verdictOf(a, at));
      if (historyFactorsKept()) verdict_factors_.push_back(a.factor);
    }
    a.factor.reset();
  }
  while (!attached_.empty() && !attached_.front().factor) attached_.pop_front();
  if (!params_.keep_history)
    while (node_base_ < first_live_) {
      node_times_.pop_front();
      ++node_base_;
    }
}

void Estimator::addHeights(const std::vector<std::pair<size_t, HeightMeasurement>>& hs, const Pose3& Tk,
                           Values* vals, FactorList* fs, std::vector<Key>* roots) {
  const double c = (Tk.R_world_body * Vec3::UnitZ()).z();  // cos(tilt) of the predicted pose
  for (const auto& kh : hs) {
    const size_t k = kh.first;
    const HeightMeasurement& h = kh.second;
    if (!(c > 0.5) || k >= numNodes()) continue;  // tilted over 60 deg: the ray leaves the floor model
    if (k < first_live_) {  // its node has left the bounded window
      ++late_too_old_;
      continue;
    }
    if (!floor_init_) {
      // The floor under the first range: the node's predicted height minus the vertical part of the ray.
      const double f0 = Tk.p_body_in_world.z() - h.range_m * c;
      vals->insert(F(0), Variable::scalar(f0));
      fs->push_back(std::make_shared<PriorFactor>(F(0), vals->at(F(0)), VecX::Constant(1, params_.floor_prior_sigma_m)));
      roots->push_back(F(0));
      floor_init_ = true;
    }
    auto f = std::make_shared<HeightFactor>(X(k), F(0), h.range_m, std::max(h.sigma_m, params_.height_sigma_m));
    f->setRobustKernel(height_kernel_);
    fs->push_back(f);
    ++heights_used_;
  }
}

double Estimator::floorEstimate() const {
  return floor_init_ ? finalEstimate(F(0)).x[0] : std::numeric_limits<double>::quiet_NaN();
}

void Estimator::adaptImuNoise(double t, double dt) {
  for (const auto& in : innovations_)
    if (std::isfinite(in.z)) z2_window_.push_back({t, in.z * in.z});
  while (!z2_window_.empty() && z2_window_.front().first < t - params_.imu_noise_window_s) z2_window_.pop_front();
  if (z2_window_.size() >= 20) {
    std::vector<double> z2;
    z2.reserve(z2_window_.size());
    for (const auto& p : z2_window_) z2.push_back(p.second);
    std::nth_element(z2.begin(), z2.begin() + long(z2.size() / 2), z2.end());
    const double ratio = z2[z2.size() / 2] / 0.4549;  // 0.4549: the median of chi-square(1)
    if (ratio > 1.5) imu_scale_ *= std::exp(std::log(4.0) * dt);
    else if (ratio < 0.67) imu_scale_ *= std::exp(-std::log(2.0) * dt);
    imu_scale_ = std::min(params_.imu_noise_max_scale, std::max(1.0, imu_scale_));
  }
  imu_scale_max_ = std::max(imu_scale_max_, imu_scale_);
  imu_scale_sum_ += imu_scale_;
  ++imu_scale_n_;
}

void Estimator::addRangeErrorStates(size_t k, double dt, const std::vector<RangeMeasurement>& ranges, const Pose3& Tk,
                                    Values* vals, FactorList* fs) {
  // A zero-length interval (two nodes at one stamp cannot happen on the grid) would make the process factors
  // singular; the grid's spacing is 1 / node_rate_hz > 0.
  const double T = std::max(dt, 1e-6);
  if (bias_model_ == BiasModel::kRandomWalk || bias_model_ == BiasModel::kGaussMarkov) {
    for (const auto& kv : bs_by_id_) {
      const int id = kv.first;
      const Key a = biasKey(k - 1, id), b = biasKey(k, id);
      const double mu = 0.0;  // the Gauss-Markov mean: what the calibration left, zero on average
      if (bias_model_ == BiasModel::kRandomWalk) {
        vals->insert(b, Variable::scalar(bias_newest_[id]));
        fs->push_back(std::make_shared<GaussMarkovFactor>(GaussMarkovFactor::randomWalk(a, b, params_.range_bias_walk, T)));
      } else {
        auto f = std::make_shared<GaussMarkovFactor>(
            GaussMarkovFactor::firstOrder(a, b, params_.range_bias_sigma_m, params_.range_bias_tau_s, mu, T));
        vals->insert(b, Variable::scalar(mu + f->phi() * (bias_newest_[id] - mu)));
        fs->push_back(f);
      }
    }
    addBiasMeanFactor(k, fs);
  }
  if (clock_on_) {
    Eigen::Vector2d c(clock_newest_[0] + T * clock_newest_[1], clock_newest_[1]);
    if (!clock_informed_) {
      // The first pseudoranges: start the offset at their median excess over the predicted distance, so that the
      // first linearisation is near the solution (the clock prior is loose; the factors are linear in it).
      std::vector<double> excess;
      const Vec3 p_ant = Tk.p_body_in_world + Tk.R_world_body * params_.lever_arm_body_m;
      for (const auto& r : ranges) {
        if (r.type != MeasurementType::kPseudorange) continue;
        Vec3 g;
        excess.push_back(r.range_m - (predictMeasurement(r, p_ant, &g) - clock_pred_));
      }
      if (!excess.empty()) {
        std::nth_element(excess.begin(), excess.begin() + excess.size() / 2, excess.end());
        c[0] = excess[excess.size() / 2];
        clock_informed_ = true;
      }
    }
    clock_pred_ = c[0];
    vals->insert(C(k), Variable::clock(c[0], c[1]));
    fs->push_back(std::make_shared<ClockFactor>(C(k - 1), C(k), params_.clock_offset_psd, params_.clock_drift_psd, T));
  }
}

void Estimator::addBiasMeanFactor(size_t k, FactorList* fs) const {
  if (!(params_.range_bias_mean_sigma_m > 0.0)) return;
  // mean(beta_i) is held at 0: the input path already removed the deployment's calibrated range_bias_m.
  std::vector<Key> keys;
  for (const auto& kv : bs_by_id_) keys.push_back(biasKey(k, kv.first));
  fs->push_back(std::make_shared<MeanFactor>(keys, params_.range_bias_mean_sigma_m, 0.0));
}

void Estimator::readRangeErrorStates(size_t k) {
  if (bias_model_ != BiasModel::kNone)
    for (auto& kv : bias_newest_) kv.second = smoother_.estimate(biasKey(k, kv.first)).x[0];
  if (clock_on_) clock_newest_ = smoother_.estimate(C(k)).x.head<2>();
}

RangeVerdict Estimator::verdictOf(const Attached& a, const Values& at) {
  RangeVerdict v;
  v.node = a.node;
  v.meas = a.meas;
  v.flagged_online = a.flagged_online;
  v.flagged_final = a.factor->downweighted(at);
  return v;
}

std::vector<std::pair<size_t, RangeMeasurement>> Estimator::attachedRanges() const {
  std::vector<std::pair<size_t, RangeMeasurement>> out;
  out.reserve(attached_.size());
  for (const Attached& a : attached_)
    if (a.factor) out.push_back({a.node, a.meas});
  return out;
}

std::vector<RangeVerdict> Estimator::rangeVerdicts() const {
  std::vector<RangeVerdict> out;
  out.reserve(verdict_archive_.size() + attached_.size() + gated_ranges_.size());
  out = verdict_archive_;
  if (refined_history_)  // the archived ranges' final verdicts at the whole flight's solution
    for (size_t i = 0; i < out.size(); ++i) out[i].flagged_final = verdict_factors_[i]->downweighted(*refined_history_);
  const Values est = refined_history_ ? *refined_history_ : attached_.empty() ? Values() : smoother_.estimate();
  for (const Attached& a : attached_)
    if (a.factor) out.push_back(verdictOf(a, est));  // (a null factor: archived)
  for (const auto& g : gated_ranges_) {
    RangeVerdict v;
    v.node = g.first;
    v.meas = g.second;
    v.gated = v.flagged_online = v.flagged_final = true;
    out.push_back(v);
  }
  return out;
}

double NlosDetection::precision() const {
  const size_t flagged = true_positive + false_positive;
  return flagged == 0 ? std::numeric_limits<double>::quiet_NaN() : double(true_positive) / double(flagged);
}

double NlosDetection::recall() const {
  const size_t nlos = true_positive + false_negative;
  return nlos == 0 ? std::numeric_limits<double>::quiet_NaN() : double(true_positive) / double(nlos);
}

NlosDetection nlosDetection(const std::vector<RangeVerdict>& verdicts, bool final_estimate) {
  NlosDetection d;
  for (const auto& v : verdicts) {
    if (v.meas.los_truth == LosTruth::kUnknown) continue;
    ++d.ranges_with_truth;
    const bool flagged = final_estimate ? v.flagged_final : v.flagged_online;
    const bool nlos = v.meas.los_truth == LosTruth::kNlos;
    if (nlos) ++(flagged ? d.true_positive : d.false_negative);
    else ++(flagged ? d.false_positive : d.true_negative);
  }
  return d;
}

std::map<int, double> Estimator::rangeBiasEstimates() const {
  std::map<int, double> out;
  if (bias_model_ == BiasModel::kNone || !initialized_) return out;
  for (const auto& kv : bs_by_id_) out[kv.first] = finalEstimate(biasKey(numNodes() - 1, kv.first)).x[0];
  return out;
}

std::map<int, Vec3> Estimator::bsPositionEstimates() const {
  std::map<int, Vec3> out;
  if (!initialized_) return out;
  for (const auto& kv : bs_by_id_)
    out[kv.first] = stationIsVariable(kv.first) ? Vec3(finalEstimate(L(kv.first)).x.head<3>()) : kv.second;
  return out;
}

std::vector<Eigen::Vector2d> Estimator::clockEstimates() const {
  std::vector<Eigen::Vector2d> out;
  if (!clock_on_ || !initialized_) return out;
  if (refined_history_) {
    for (size_t i = 0; i < numNodes(); ++i) out.push_back(refined_history_->at(C(i)).x.head<2>());
    return out;
  }
  out = clock_archive_;
  for (size_t i = first_live_; i < numNodes(); ++i) out.push_back(smoother_.estimate(C(i)).x.head<2>());
  return out;
}

bool Estimator::historyFactorsKept() const {
  return params_.refine_history && params_.keep_history && bounded();
}

void Estimator::keepHistory(const FactorList& fs, const Values& vals, const std::vector<Key>& roots) {
  if (!historyFactorsKept()) return;
  history_.push_back({fs, vals.keys(), roots});
}

int Estimator::refine(int max_iterations) {
  if (!initialized_) return 0;
  if (!historyFactorsKept() || first_live_ == 0 || max_iterations <= 0) return smoother_.refine(max_iterations);
  // The whole flight in a full smoother: each update replayed in its order, its new variables at the estimate they
  // left the window with (or the window's estimate), so that the groups are the full smoother's. The replay only
  // factorises (nothing is relinearised, the back-substitution is left to refine()); refine() then relinearises
  // and solves as it does at the end of a full run. The window's marginal priors are the smoother's own factors,
  // not among these.
  backend::SmootherParams sp = smoother_.params();
  sp.window_groups = 0;
  sp.relinearize_threshold = std::numeric_limits<double>::infinity();
  sp.backsubstitute_max_groups = 1;
  backend::IncrementalSmoother full(sp);
  const Values live = smoother_.estimate();
  for (const HistoryUpdate& u : history_) {
    Values start;
    for (const Key k : u.keys) start.insert(k, history_values_.exists(k) ? history_values_.at(k) : live.at(k));
    full.update(u.factors, start, u.roots);
  }
  const int iterations = full.refine(max_iterations);
  refined_history_ = full.estimate();
  return iterations;
}

Variable Estimator::finalEstimate(Key k) const {
  return refined_history_ ? refined_history_->at(k) : smoother_.estimate(k);
}

std::vector<NavState> Estimator::smoothed() const {
  std::vector<NavState> out;
  if (!initialized_) return out;
  if (refined_history_) {
    for (size_t i = 0; i < numNodes(); ++i) {
      NavState s;
      s.t_s = nodeTime(i);
      s.pose = refined_history_->pose(X(i));
      s.v_world = refined_history_->vec3(V(i));
      s.bias = refined_history_->bias(B(i));
      out.push_back(s);
    }
    return out;
  }
  out = archive_;
  const Values est = smoother_.estimate();
  for (size_t i = first_live_; i < numNodes(); ++i) {
    NavState s;
    s.t_s = nodeTime(i);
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
  return smoother_.marginalCovariance(X(numNodes() - 1));
}

MatX Estimator::newestPoseVelocityCovariance() const {
  if (!initialized_) return MatX();
  const size_t k = numNodes() - 1;
  return smoother_.jointMarginalCovariance({X(k), V(k)});
}

}  // namespace pipeline
}  // namespace til
