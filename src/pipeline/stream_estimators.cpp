#include "toa_imu_localization/pipeline/stream_estimators.h"

#include <chrono>
#include <cmath>
#include <functional>
#include <stdexcept>

namespace til {
namespace pipeline {

GraphStreamEstimator::GraphStreamEstimator(const EstimatorParams& p, int refine_iterations)
    : est_(p), refine_iterations_(refine_iterations) {}

std::optional<StreamUpdate> GraphStreamEstimator::step(const Epoch& e) {
  last_ = est_.addEpoch(e);
  StreamUpdate su;
  su.epoch = e.index;
  su.t_s = last_.t_s;
  su.state = last_.newest;
  su.time_ms = last_.time_ms;
  su.num_ranges = last_.num_ranges;
  su.status = backend::toString(last_.result.status);
  damped_ += last_.result.status == backend::UpdateStatus::kDamped;
  failed_ += last_.result.status == backend::UpdateStatus::kFailed;
  return su;
}

void GraphStreamEstimator::finish() {
  if (!est_.initialized()) return;
  const auto t = std::chrono::steady_clock::now();
  refined_ = est_.smoother().refine(refine_iterations_);
  refine_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

std::map<std::string, double> GraphStreamEstimator::diagnostics() const {
  return {{"nodes", double(est_.numNodes())}, {"range_factors", double(est_.attachedRanges().size())},
          {"updates_damped", double(damped_)}, {"updates_failed", double(failed_)},
          {"refine_iterations", double(refined_)}, {"refine_ms", refine_ms_}};
}

const std::vector<std::string>& streamEstimatorNames() {
  static const std::vector<std::string> n = {"graph", "pf", "eskf", "multilateration"};
  return n;
}

namespace {

double toNumber(const std::string& key, const std::string& v) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || !std::isfinite(x))
    throw std::invalid_argument("setting " + key + " needs a number, got '" + v + "'");
  return x;
}

// A table of settable fields: key -> setter from a string.
using Setters = std::map<std::string, std::function<void(const std::string&)>>;

void addInputSetters(Setters& s, baseline::EpochInputParams* in) {
  s["epoch_rate_hz"] = [in](const std::string& v) { in->epoch_rate_hz = toNumber("epoch_rate_hz", v); };
  s["range_time_tolerance_s"] = [in](const std::string& v) {
    in->range_time_tolerance_s = toNumber("range_time_tolerance_s", v);
  };
  s["max_imu_gap_s"] = [in](const std::string& v) { in->max_imu_gap_s = toNumber("max_imu_gap_s", v); };
}

#define TIL_NUM(obj, field) s[#field] = [p = &(obj)](const std::string& v) { p->field = decltype(p->field)(toNumber(#field, v)); }

Setters pfSetters(baseline::PfParams& P) {
  Setters s;
  addInputSetters(s, &P.input);
  TIL_NUM(P, particles);
  TIL_NUM(P, beta);
  TIL_NUM(P, pow_factor);
  TIL_NUM(P, kld_bin_m);
  TIL_NUM(P, kld_epsilon);
  TIL_NUM(P, kld_z);
  TIL_NUM(P, kld_min_particles);
  TIL_NUM(P, kld_max_particles);
  TIL_NUM(P, acc_noise);
  TIL_NUM(P, acc_noise_z);
  TIL_NUM(P, gyro_noise);
  TIL_NUM(P, yaw_noise);
  TIL_NUM(P, acc_bias_rw);
  TIL_NUM(P, gyro_bias_rw);
  TIL_NUM(P, pos_jitter);
  TIL_NUM(P, range_sigma_scale);
  TIL_NUM(P, likelihood_floor_sigmas);
  TIL_NUM(P, init_pos_sigma_m);
  TIL_NUM(P, init_vel_sigma_mps);
  TIL_NUM(P, init_rot_sigma_rad);
  TIL_NUM(P, init_bias_gyro_sigma);
  TIL_NUM(P, init_bias_acc_sigma);
  TIL_NUM(P, reinit_pos_sigma_m);
  TIL_NUM(P, reinit_vel_sigma_mps);
  TIL_NUM(P, reinit_after_collapses);
  s["resampling"] = [p = &P](const std::string& v) { p->resampling = v; };
  s["model"] = [p = &P](const std::string& v) { p->model = v; };
  s["adaptive"] = [p = &P](const std::string& v) {
    if (v == "true" || v == "1") p->adaptive = true;
    else if (v == "false" || v == "0") p->adaptive = false;
    else throw std::invalid_argument("setting adaptive must be true or false, got '" + v + "'");
  };
  return s;
}

Setters eskfSetters(baseline::EskfParams& P) {
  Setters s;
  addInputSetters(s, &P.input);
  TIL_NUM(P, acc_noise_scale);
  TIL_NUM(P, gyro_noise_scale);
  TIL_NUM(P, acc_rw_scale);
  TIL_NUM(P, gyro_rw_scale);
  TIL_NUM(P, range_sigma_scale);
  TIL_NUM(P, gate_chi2);
  TIL_NUM(P, init_pos_sigma_m);
  TIL_NUM(P, init_vel_sigma_mps);
  TIL_NUM(P, init_rot_sigma_rad);
  TIL_NUM(P, init_bias_gyro_sigma);
  TIL_NUM(P, init_bias_acc_sigma);
  return s;
}

Setters mlatSetters(baseline::MultilaterationParams& P) {
  Setters s;
  addInputSetters(s, &P.input);
  TIL_NUM(P, min_stations);
  TIL_NUM(P, max_iterations);
  TIL_NUM(P, tol_m);
  TIL_NUM(P, max_condition);
  TIL_NUM(P, max_chi2_per_dof);
  TIL_NUM(P, max_step_m);
  return s;
}

Setters graphSetters(EstimatorParams& P, int& refine) {
  Setters s;
  s["relinearize_threshold"] = [p = &P](const std::string& v) {
    p->smoother.relinearize_threshold = toNumber("relinearize_threshold", v);
  };
  s["integration_sigma"] = [p = &P](const std::string& v) { p->imu.integration_sigma = toNumber("integration_sigma", v); };
  s["refine_iterations"] = [r = &refine](const std::string& v) { *r = int(toNumber("refine_iterations", v)); };
  s["range_robust_kernel"] = [p = &P](const std::string& v) { p->range_robust_kernel = v; };
  s["range_robust_threshold"] = [p = &P](const std::string& v) {
    p->range_robust_threshold = toNumber("range_robust_threshold", v);
  };
  return s;
}

#undef TIL_NUM

void apply(const std::string& name, Setters& s, const std::map<std::string, std::string>& settings) {
  for (const auto& kv : settings) {
    auto it = s.find(kv.first);
    if (it == s.end()) {
      std::string keys;
      for (const auto& k : s) keys += " " + k.first;
      throw std::invalid_argument("estimator " + name + " has no setting '" + kv.first + "' (settings:" + keys + ")");
    }
    it->second(kv.second);
  }
}

baseline::EpochInputParams inputFor(const OfflineOptions& opt) {
  baseline::EpochInputParams in;
  in.imu = opt.estimator.imu;
  in.epoch_rate_hz = opt.estimator.node_rate_hz;
  in.range_time_tolerance_s = opt.estimator.range_time_tolerance_s;
  in.range_sigma_floor_m = opt.estimator.range_sigma_floor_m;
  in.max_range_m = opt.estimator.max_range_m;
  in.max_imu_gap_s = opt.estimator.max_imu_gap_s;
  in.base_stations = paperBaseStations(opt.num_bs);
  return in;
}

}  // namespace

std::vector<std::string> settingKeys(const std::string& name) {
  Setters s;
  baseline::PfParams pf;
  baseline::EskfParams ek;
  baseline::MultilaterationParams ml;
  EstimatorParams gp;
  int r = 0;
  if (name == "pf") s = pfSetters(pf);
  else if (name == "eskf") s = eskfSetters(ek);
  else if (name == "multilateration") s = mlatSetters(ml);
  else if (name == "graph") s = graphSetters(gp, r);
  else throw std::invalid_argument("unknown estimator '" + name + "'");
  std::vector<std::string> out;
  for (const auto& kv : s) out.push_back(kv.first);
  return out;
}

std::unique_ptr<StreamEstimator> makeStreamEstimator(const std::string& name, const OfflineOptions& opt,
                                                     const std::map<std::string, std::string>& settings,
                                                     std::uint64_t seed) {
  if (name == "graph") {
    EstimatorParams p = opt.estimator;
    p.base_stations = paperBaseStations(opt.num_bs);
    int refine = opt.refine_iterations;
    Setters s = graphSetters(p, refine);
    apply(name, s, settings);
    return std::make_unique<GraphStreamEstimator>(p, refine);
  }
  if (name == "pf") {
    baseline::PfParams p;
    p.input = inputFor(opt);
    p.seed = seed;
    Setters s = pfSetters(p);
    apply(name, s, settings);
    return std::make_unique<baseline::ParticleFilter>(p);
  }
  if (name == "eskf") {
    baseline::EskfParams p;
    p.input = inputFor(opt);
    p.lever_arm_body_m = opt.estimator.lever_arm_body_m;
    Setters s = eskfSetters(p);
    apply(name, s, settings);
    return std::make_unique<baseline::Eskf>(p);
  }
  if (name == "multilateration") {
    baseline::MultilaterationParams p;
    p.input = inputFor(opt);
    Setters s = mlatSetters(p);
    apply(name, s, settings);
    return std::make_unique<baseline::MultilaterationEstimator>(p);
  }
  throw std::invalid_argument("unknown estimator '" + name + "' (graph, pf, eskf, multilateration; gtsam runs through "
                              "scripts/offline_run)");
}

}  // namespace pipeline
}  // namespace til
