#include "toa_imu_localization/experiment/consistency.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>

#include "toa_imu_localization/backend/imu_factor.h"
#include "toa_imu_localization/backend/prior_factors.h"
#include "toa_imu_localization/backend/range_factor.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/input/ground_truth_buffer.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/estimation/stream_estimators.h"

namespace til {
namespace pipeline {

namespace {

using backend::Key;

/// The newest node's estimate and its marginal position covariance after an update (what the odometry output
/// carries).
struct Online {
  size_t node;
  Vec3 p;
  Mat3 P;
};

double neesOf(const Vec3& e, const Mat3& P) {
  const Mat3 S = 0.5 * (P + P.transpose());
  return e.dot(S.ldlt().solve(e));
}

/// Regularised lower incomplete gamma P(a, x): series for x < a + 1, Lentz continued fraction for the complement
/// otherwise (Press et al., Numerical Recipes, 3rd ed., sec. 6.2).
double gammaP(double a, double x) {
  if (x <= 0.0) return 0.0;
  const double lg = std::lgamma(a);
  if (x < a + 1.0) {
    double sum = 1.0 / a, term = sum;
    for (int n = 1; n < 10000 && std::abs(term) > 1e-16 * std::abs(sum); ++n) sum += (term *= x / (a + n));
    return sum * std::exp(-x + a * std::log(x) - lg);
  }
  const double tiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 10000; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < tiny) d = tiny;
    c = b + an / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::abs(del - 1.0) < 1e-16) break;
  }
  return 1.0 - std::exp(-x + a * std::log(x) - lg) * h;
}

}  // namespace

double chiSquareQuantile(double p, double k) {
  if (!(p > 0.0 && p < 1.0) || !(k > 0.0)) throw std::invalid_argument("chiSquareQuantile: need 0 < p < 1, k > 0");
  // The chi2(k) CDF is P(k/2, x/2); bisection on it (monotone), bracketed by [0, hi] with hi doubled until above.
  double lo = 0.0, hi = std::max(1.0, 2.0 * k);
  while (gammaP(0.5 * k, 0.5 * hi) < p) hi *= 2.0;
  for (int i = 0; i < 200 && hi - lo > 1e-12 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (gammaP(0.5 * k, 0.5 * mid) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

Interval neesAverageInterval(size_t samples, int dof, double confidence) {
  if (samples == 0 || dof <= 0 || !(confidence > 0.0 && confidence < 1.0))
    throw std::invalid_argument("neesAverageInterval: need samples > 0, dof > 0, 0 < confidence < 1");
  const double k = double(samples) * dof, alpha = 1.0 - confidence;
  return {chiSquareQuantile(alpha / 2, k) / double(samples), chiSquareQuantile(1.0 - alpha / 2, k) / double(samples)};
}

namespace {

// The node a variable belongs to: a range bias RB(node, bs) carries the node in its index (values.h); the other
// per-node symbols (x, v, b, c) are indexed by the node itself. Base stations ('l') belong to none (the root group).
size_t nodeOfKey(Key k) {
  const std::uint64_t i = backend::symbolIndex(k);
  return backend::symbolTag(k) == 'r' ? size_t(i / backend::kMaxBiasBsId) : size_t(i);
}

}  // namespace

std::vector<Mat3> pcrbPositionCovariances(const Estimator& est, const backend::Values& truth, int stride) {
  if (stride < 1) throw std::invalid_argument("pcrbPositionCovariances: stride must be >= 1");
  const size_t n = est.numNodes();
  // The same factors, fed node by node as the estimator fed them (same elimination order: one group per node,
  // base stations and constant range biases in the root group), each with its newest node. Never relinearised, so
  // every linearisation, and so the information matrix, is taken at the truth.
  std::vector<backend::FactorList> by_node(n);
  for (const auto& f : est.smoother().factors()) {
    size_t newest = 0;
    for (Key k : f->keys())
      if (backend::symbolTag(k) != 'l') newest = std::max(newest, nodeOfKey(k));
    if (newest >= n) throw std::logic_error("pcrbPositionCovariances: a factor refers to a node past the graph");
    by_node[newest].push_back(f);
  }
  // Every variable of the graph at its true value, grouped by node.
  std::vector<backend::Values> vals_by_node(n);
  std::vector<Key> roots;
  const bool constant_bias = est.params().range_bias_model == "constant";
  for (const auto& kv : est.smoother().linearizationPoint()) {
    const Key k = kv.first;
    if (!truth.exists(k))
      throw std::invalid_argument("pcrbPositionCovariances: no true value of variable " + backend::keyToString(k));
    const bool root = backend::symbolTag(k) == 'l' || (constant_bias && backend::symbolTag(k) == 'r');
    const size_t node = backend::symbolTag(k) == 'l' ? 0 : nodeOfKey(k);
    if (node >= n) throw std::logic_error("pcrbPositionCovariances: a variable refers to a node past the graph");
    vals_by_node[node].insert(k, truth.at(k));
    if (root) roots.push_back(k);
  }
  backend::SmootherParams sp = est.smoother().params();
  sp.relinearize_threshold = 1e300;
  sp.relinearize_max_depth = 0;
  backend::IncrementalSmoother bound(sp);
  for (size_t i = 0; i < n; ++i) bound.update(by_node[i], vals_by_node[i], i == 0 ? roots : std::vector<Key>{});
  std::vector<Mat3> out;
  for (size_t i = 0; i < n; i += size_t(stride)) out.push_back(bound.marginalCovariance(backend::X(i)).block<3, 3>(3, 3));
  return out;
}

SeedConsistency runConsistencySeed(std::uint64_t seed, const ConsistencyOptions& opt) {
  if (opt.stations.empty()) throw std::invalid_argument("runConsistencySeed: no base stations");
  if (opt.node_stride < 1) throw std::invalid_argument("runConsistencySeed: node_stride must be >= 1");
  synthetic::FlightOptions fo;
  fo.duration_s = opt.duration_s;
  fo.seed = seed;
  const synthetic::SyntheticFlight flight = synthetic::generateFlight(fo);
  const auto& gt = flight.dataset.groundtruth;

  OfflineOptions oo;
  oo.stations = opt.stations;
  oo.estimator = opt.estimator;
  oo.estimator.setStations(opt.stations);
  // The graph estimator as every run builds it (the factory), recording its newest estimate after each update.
  const std::unique_ptr<StreamEstimator> made = makeStreamEstimator("graph", oo);
  auto* graph = dynamic_cast<GraphStreamEstimator*>(made.get());
  if (!graph) throw std::logic_error("runConsistencySeed: the factory's graph estimator is not a GraphStreamEstimator");
  std::vector<Online> online;
  const auto record = [&](const StreamUpdate& u, const Epoch& e) {
    online.push_back({e.index, u.state.pose.p_body_in_world, graph->poseCovariance().block<3, 3>(3, 3)});
  };
  const StreamRunResult run =
      runOfflineWith(flight.dataset, oo, gaussianRangeSource(opt.range_sigma_m, seed), *graph, record);
  if (run.failed || run.errors > 0) throw std::runtime_error("runConsistencySeed: the estimator failed on seed " + std::to_string(seed));
  const Estimator& est = graph->estimator();
  const size_t n = est.numNodes();

  // The true state of each node: the flight's sample at the node's stamp (nodes lie on the 200 Hz grid).
  const double t0 = gt.front().t_s, dt = 1.0 / fo.rate_hz;
  auto sampleOf = [&](double t) {
    const long k = std::lround((t - t0) / dt);
    if (k < 0 || size_t(k) >= gt.size() || std::abs(gt[size_t(k)].t_s - t) > 1e-6)
      throw std::logic_error("runConsistencySeed: node at t = " + std::to_string(t) + " s is not on the flight's grid");
    return size_t(k);
  };
  backend::Values truth;
  for (size_t i = 0; i < n; ++i) {
    const size_t k = sampleOf(est.nodeTime(i));
    truth.insert(backend::X(i), backend::Variable::pose(gt[k].q_world_body.toRotationMatrix(), gt[k].p_body_in_world));
    truth.insert(backend::V(i), backend::Variable::vec3(flight.v_world[k]));
    truth.insert(backend::B(i), backend::Variable::bias(flight.biases[k].gyro_radps, flight.biases[k].acc_mps2));
  }
  for (const auto& s : opt.stations) truth.insert(backend::L(std::uint64_t(s.bs.id)), backend::Variable::vec3(s.bs.p_in_world));
  // Range-bias states: the Gaussian ranges carry no bias, but the input path subtracts a station's calibrated
  // range_bias_m (if the deployment has one), so what the states see is truly -range_bias_m (0 without one).
  const auto calibrated = rangeBiasesOf(opt.stations);
  for (const auto& kv : est.smoother().linearizationPoint())
    if (backend::symbolTag(kv.first) == 'r') {
      const auto c = calibrated.find(int(backend::symbolIndex(kv.first) % backend::kMaxBiasBsId));
      truth.insert(kv.first, backend::Variable::scalar(c == calibrated.end() ? 0.0 : -c->second));
    }

  SeedConsistency out;
  out.seed = seed;
  out.num_nodes = n;
  auto summarise = [](const std::vector<NeesSample>& v, double* nees, double* ate, double* tr) {
    double a = 0, b = 0, c = 0;
    for (const auto& s : v) a += s.nees, b += s.err2_m2, c += s.trace_m2;
    const double m = double(std::max<size_t>(1, v.size()));
    *nees = a / m, *ate = std::sqrt(b / m), *tr = std::sqrt(c / m);
  };
  for (const auto& o : online) {
    const Vec3 e = o.p - truth.pose(backend::X(o.node)).p_body_in_world;
    out.online.push_back({o.node, est.nodeTime(o.node) - est.nodeTime(0), neesOf(e, o.P), e.squaredNorm(), o.P.trace(), 0.0});
  }
  summarise(out.online, &out.mean_nees_online, &out.ate_online_m, &out.sqrt_trace_online_m);

  for (const auto& f : est.smoother().factors()) {
    const char* kind = dynamic_cast<const backend::ImuFactor*>(f.get())              ? "imu"
                       : dynamic_cast<const backend::BiasRandomWalkFactor*>(f.get()) ? "bias_walk"
                       : dynamic_cast<const backend::RangeFactor*>(f.get())          ? "range"
                       : dynamic_cast<const backend::PriorFactor*>(f.get())          ? "prior"
                                                                                     : "other";
    const VecX r = f->evaluate(truth, nullptr);
    auto& acc = out.truth_chi2[kind];
    acc.first += (f->sqrtInformation() * r).squaredNorm();
    acc.second += double(f->residualDim());
  }
  const std::vector<Mat3> pcrb = pcrbPositionCovariances(est, truth, opt.node_stride);
  const std::vector<NavState> sm = est.smoothed();
  double pcrb_sum = 0, pcrb_z_sum = 0, err_z_sum = 0;
  for (size_t i = 0, j = 0; i < n; i += size_t(opt.node_stride), ++j) {
    const Mat3 P = est.smoother().marginalCovariance(backend::X(i)).block<3, 3>(3, 3);
    const Vec3 e = sm[i].pose.p_body_in_world - truth.pose(backend::X(i)).p_body_in_world;
    out.smoothed.push_back({i, est.nodeTime(i) - est.nodeTime(0), neesOf(e, P), e.squaredNorm(), P.trace(), pcrb[j].trace(),
                            e.z() * e.z(), pcrb[j](2, 2)});
    pcrb_sum += pcrb[j].trace();
    pcrb_z_sum += pcrb[j](2, 2);
    err_z_sum += e.z() * e.z();
  }
  summarise(out.smoothed, &out.mean_nees_smoothed, &out.ate_smoothed_m, &out.sqrt_trace_smoothed_m);
  out.sqrt_pcrb_m = std::sqrt(pcrb_sum / double(std::max<size_t>(1, out.smoothed.size())));
  out.sqrt_pcrb_z_m = std::sqrt(pcrb_z_sum / double(std::max<size_t>(1, out.smoothed.size())));
  out.rmse_z_smoothed_m = std::sqrt(err_z_sum / double(std::max<size_t>(1, out.smoothed.size())));
  // Cross-check against the evaluation's association (nearest ground truth within 20 ms): the same ATE.
  Trajectory st;
  for (const auto& s : sm) st.push_back(toStamped(s.t_s, s.pose));
  if (opt.node_stride == 1) {
    const double ate_eval = eval::positionErrors(eval::associate(st, gt)).ate_rmse_m;
    if (std::abs(ate_eval - out.ate_smoothed_m) > 1e-9 + 1e-6 * ate_eval)
      throw std::logic_error("runConsistencySeed: node truth and the evaluation's association disagree");
  }
  return out;
}

}  // namespace pipeline
}  // namespace til
