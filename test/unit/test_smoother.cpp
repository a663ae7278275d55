// The incremental smoother against the batch Levenberg-Marquardt optimum on the same graph, its marginal
// covariances against a dense inverse, its behaviour on ill-conditioned graphs, and its per-update structure.
#include <gtest/gtest.h>

#include <pthread.h>

#include <algorithm>
#include <functional>
#include <map>
#include <random>
#include <cmath>
#include <string>

#include "helpers/sim_flight.h"
#include "toa_imu_localization/backend/batch_solver.h"
#include "toa_imu_localization/backend/imu_factor.h"
#include "toa_imu_localization/backend/incremental_smoother.h"
#include "toa_imu_localization/backend/prior_factors.h"
#include "toa_imu_localization/backend/range_error_factors.h"
#include "toa_imu_localization/common/so3.h"
#include "toa_imu_localization/estimation/estimator.h"
#include "helpers/stations.h"
#include "toa_imu_localization/input/input_sequencer.h"

using namespace til;
using namespace til::backend;
using til::pipeline::Estimator;
using til::pipeline::EstimatorParams;
using til::NavState;
using til::pipeline::NodeUpdate;

namespace {

struct FlightRun {
  std::unique_ptr<Estimator> est;
  std::vector<NodeUpdate> updates;
};

FlightRun runFlight(double duration, int num_bs, double sigma, EstimatorParams p = {}, double noise_scale = 1.0,
                    const std::function<void(Estimator&)>& setup = {}) {
  const auto flight = til::testing::simulateFlight(duration, noise_scale, Vec3(0.002, -0.003, 0.001), Vec3(0.05, -0.03, 0.02), 11);
  p.base_stations = til::testing::paperPositions(num_bs);
  const auto ranges = til::testing::simulateRanges(duration, 5.0, p.base_stations, sigma, 12);
  FlightRun run;
  run.est = std::make_unique<Estimator>(p);
  if (setup) setup(*run.est);
  NavState x0;
  x0.t_s = 0.0;
  x0.pose = til::testing::simPose(0.0);
  x0.v_world = til::testing::simVelocity(0.0);
  run.est->initialize(x0);
  til::pipeline::EpochSequencer grid(p.grid());
  grid.start(x0.t_s);
  size_t ri = 0;
  for (const auto& s : flight.imu) {
    while (ri < ranges.size() && ranges[ri].t_s <= s.t_s) grid.addRange(ranges[ri++]);
    for (const auto& e : grid.addImu(s)) run.updates.push_back(run.est->addEpoch(e));
  }
  return run;
}

struct Diff {
  double pos_rms_m = 0, rot_rms_deg = 0;
};
Diff compare(const Values& a, const Values& b, size_t nodes) {
  Diff d;
  for (size_t i = 0; i < nodes; ++i) {
    d.pos_rms_m += (a.pose(X(i)).p_body_in_world - b.pose(X(i)).p_body_in_world).squaredNorm();
    const double ang = so3::Log(a.pose(X(i)).R_world_body.transpose() * b.pose(X(i)).R_world_body).norm() * 180 / M_PI;
    d.rot_rms_deg += ang * ang;
  }
  d.pos_rms_m = std::sqrt(d.pos_rms_m / nodes);
  d.rot_rms_deg = std::sqrt(d.rot_rms_deg / nodes);
  return d;
}

}  // namespace

TEST(IncrementalSmoother, MatchesConvergedBatchOptimum) {
  FlightRun run = runFlight(40.0, 5, 0.18);
  auto& sm = run.est->smoother();
  // As it ran (relinearisation threshold 0.1, wildfire 1e-3): within a centimetre of the optimum.
  const Values running = sm.estimate();
  // Then the final refinement with the smoother's own factorisation.
  EXPECT_GE(sm.refine(), 1);
  const Values inc = sm.estimate();
  Values batch = running;
  const BatchResult br = optimizeBatch(sm.factors(), batch);
  ASSERT_TRUE(br.converged) << br.status;
  const Diff d0 = compare(running, batch, run.est->numNodes());
  EXPECT_LT(d0.pos_rms_m, 1e-2);
  const Diff d = compare(inc, batch, run.est->numNodes());
  // The targets of the estimation-core issue: 1 mm RMS position and 0.01 deg RMS rotation to the optimum.
  EXPECT_LT(d.pos_rms_m, 1e-3);
  EXPECT_LT(d.rot_rms_deg, 1e-2);
  // And the incremental solution is (nearly) as good as the optimum in cost: within 0.1 % of it.
  EXPECT_LT(totalError(sm.factors(), inc), br.final_error * 1.001 + 1e-9);
  // The estimate is close to the truth too (5 BSs at 0.18 m: tens of cm at worst over a 40 s flight).
  double worst = 0;
  for (size_t i = 0; i < run.est->numNodes(); ++i)
    worst = std::max(worst, (inc.pose(X(i)).p_body_in_world - til::testing::simPose(0.1 * i).p_body_in_world).norm());
  EXPECT_LT(worst, 0.5);
}

TEST(IncrementalSmoother, BatchFromPredictionReachesTheSameCost) {
  // Batch LM started from the raw IMU prediction (not from the incremental result) reaches the same cost as the
  // refined incremental estimate: within 0.1 % (the cost is flat along the weakly observable yaw direction, so
  // the two stop at slightly different points of the same valley).
  FlightRun run = runFlight(15.0, 4, 0.18);
  auto& sm = run.est->smoother();
  sm.refine();
  Values from_lin = sm.linearizationPoint();
  const BatchResult br = optimizeBatch(sm.factors(), from_lin);
  ASSERT_TRUE(br.converged);
  EXPECT_LT(br.final_error, br.initial_error);
  const double inc_cost = totalError(sm.factors(), sm.estimate());
  EXPECT_NEAR(inc_cost, br.final_error, 1e-3 * br.final_error);
  EXPECT_LT(compare(sm.estimate(), from_lin, run.est->numNodes()).pos_rms_m, 1e-2);
}

TEST(IncrementalSmoother, RefineStopsOnceAnIterationNoLongerLowersTheCost) {
  // With a relinearisation threshold of 1e-12, the refinement without its cost test runs until no tangent
  // component moves by that much, to rounding; with it, it stops once an iteration lowers the cost by less than
  // 1e-5 relatively, iterations earlier. What those iterations would still add is below that: the two costs agree
  // within 1e-5 relatively and the positions within 0.1 mm (Gauss-Newton converges linearly at worst near the
  // optimum).
  FlightRun a = runFlight(15.0, 4, 0.18), b = runFlight(15.0, 4, 0.18);
  const int full = a.est->smoother().refine(20, 1e-12, 0.0);
  const int stopped = b.est->smoother().refine(20, 1e-12, 1e-5);
  EXPECT_LT(stopped, full) << "the cost test did not end the refinement earlier";
  EXPECT_GE(stopped, 1);
  const double ca = a.est->smoother().cost(), cb = b.est->smoother().cost();
  EXPECT_LE(ca, cb * (1.0 + 1e-9));  // more iterations: not worse
  EXPECT_NEAR(cb, ca, 1e-5 * ca);
  EXPECT_LT(compare(a.est->smoother().estimate(), b.est->smoother().estimate(), a.est->numNodes()).pos_rms_m, 1e-4);
  EXPECT_NEAR(ca, totalError(a.est->smoother().factors(), a.est->smoother().estimate()), 1e-9 * ca);
}

TEST(IncrementalSmoother, RefineKeepsDeepFrontalFactorsWithinItsBudgetOnly) {
  // 40 s at 10 Hz: 400 groups, most of them deeper than the smoother keeps frontal factors for. Keeping them from
  // an iteration's elimination to its back-substitution (the default budget), or only some of them (a budget of a
  // few groups), or none (budget 0: each formed again from its factors) gives the same numbers bit for bit: the
  // same factors at the same linearisation point. After the refinement the deep groups hold none again.
  std::vector<double> budgets = {0.0, 0.02, EstimatorParams().smoother.refine_frontal_budget_mb};
  ASSERT_GT(budgets.back(), 0.02);
  std::vector<Values> est;
  std::vector<size_t> group_bytes;
  size_t before = 0;
  for (const double mb : budgets) {
    EstimatorParams p;
    p.smoother.refine_frontal_budget_mb = mb;
    FlightRun r = runFlight(40.0, 4, 0.18, p);
    before = r.est->smoother().memoryBytes().at("groups");
    EXPECT_GE(r.est->smoother().refine(), 1);
    est.push_back(r.est->smoother().estimate());
    group_bytes.push_back(r.est->smoother().memoryBytes().at("groups"));
  }
  for (size_t i = 1; i < est.size(); ++i) {
    for (size_t k = 0; k < 400; ++k) {
      ASSERT_EQ(est[i].pose(X(k)).p_body_in_world, est[0].pose(X(k)).p_body_in_world) << "budget " << budgets[i];
      ASSERT_EQ(est[i].pose(X(k)).R_world_body, est[0].pose(X(k)).R_world_body) << "budget " << budgets[i];
    }
    EXPECT_EQ(group_bytes[i], group_bytes[0]) << "budget " << budgets[i];
  }
  // The refinement re-eliminates every group, so its blocks can grow or shrink a little; the frontal factors of
  // 160 deep groups (about 3 kB each) would add over 400 kB.
  EXPECT_LT(double(group_bytes[0]), 1.05 * double(before));
}

TEST(IncrementalSmoother, MarginalCovarianceMatchesDenseInverse) {
  FlightRun run = runFlight(3.0, 5, 0.18);
  const auto& sm = run.est->smoother();
  const Values x = sm.linearizationPoint();
  // Dense information matrix at the linearisation point, variables in key order.
  std::vector<Key> keys = x.keys();
  std::sort(keys.begin(), keys.end());
  std::map<Key, int> off;
  int n = 0;
  for (Key k : keys) {
    off[k] = n;
    n += x.at(k).dim();
  }
  MatX H = MatX::Zero(n, n);
  VecX b;
  std::vector<MatX> A;
  for (const auto& f : sm.factors()) {
    f->linearize(x, b, A);
    for (size_t i = 0; i < f->keys().size(); ++i)
      for (size_t j = 0; j < f->keys().size(); ++j)
        H.block(off[f->keys()[i]], off[f->keys()[j]], A[i].cols(), A[j].cols()) += A[i].transpose() * A[j];
  }
  const MatX Sigma = H.inverse();
  const size_t last = run.est->numNodes() - 1;
  for (Key k : {X(last), X(3), V(10), B(0), L(3)}) {
    const MatX C = sm.marginalCovariance(k);
    const MatX Cd = Sigma.block(off[k], off[k], C.rows(), C.cols());
    // Both come from the same information matrix; double precision on a condition number ~1e10 leaves ~1e-6.
    EXPECT_LT((C - Cd).cwiseAbs().maxCoeff(), 1e-5 * Cd.cwiseAbs().maxCoeff()) << keyToString(k);
  }
  const MatX J = sm.jointMarginalCovariance({X(last), L(1)});
  EXPECT_LT((J.topRightCorner(6, 3) - Sigma.block(off[X(last)], off[L(1)], 6, 3)).cwiseAbs().maxCoeff(),
            1e-5 * Sigma.block(off[X(last)], off[X(last)], 6, 6).cwiseAbs().maxCoeff());
}

TEST(IncrementalSmoother, UpdateTouchesAConstantNumberOfGroups) {
  // Structural check of "cost does not grow with the trajectory": the number of groups re-eliminated per update
  // is the same at the end of a 60 s flight as at its start (median), and small.
  FlightRun run = runFlight(60.0, 5, 0.18);
  auto median_groups = [&](size_t from, size_t to) {
    std::vector<size_t> g;
    for (size_t i = from; i < to; ++i) g.push_back(run.updates[i].result.reeliminated_groups);
    std::nth_element(g.begin(), g.begin() + g.size() / 2, g.end());
    return g[g.size() / 2];
  };
  const size_t n = run.updates.size();
  ASSERT_GT(n, 500u);
  const size_t first = median_groups(50, 50 + n / 10), last = median_groups(n - n / 10, n);
  EXPECT_LE(last, first);
  EXPECT_LE(last, 4u);
}

TEST(IncrementalSmoother, WorkBudgetBoundsEachUpdateAndLeavesTheFinalEstimateUnchanged) {
  // The same 40 s flight with and without the per-update budget. With it, no update re-eliminates more than the
  // relinearisation depth allows unless a deep variable moved by over deep_factor x the threshold, and no update
  // solves more than the wildfire budget beyond its re-eliminated groups. Without it (0 = unlimited) the worst
  // update re-eliminates far more. After refine() both reach the same optimum: the refinement (without its cost
  // test) stops once no tangent component moves by 1e-5, so each ends within about that of the optimum and the two
  // within a few times it.
  EstimatorParams unlimited;
  unlimited.smoother.relinearize_max_depth = 0;
  unlimited.smoother.backsubstitute_max_groups = 0;
  EstimatorParams budget;  // the defaults
  ASSERT_GT(budget.smoother.relinearize_max_depth, 0);
  ASSERT_GT(budget.smoother.backsubstitute_max_groups, 0);
  FlightRun a = runFlight(40.0, 4, 0.7, unlimited), b = runFlight(40.0, 4, 0.7, budget);
  size_t worst_a = 0, worst_b = 0, over_back = 0;
  for (const auto& u : a.updates) worst_a = std::max(worst_a, u.result.reeliminated_groups);
  for (const auto& u : b.updates) {
    worst_b = std::max(worst_b, u.result.reeliminated_groups);
    over_back += u.result.backsubstituted_groups >
                 u.result.reeliminated_groups + size_t(budget.smoother.backsubstitute_max_groups);
  }
  EXPECT_EQ(over_back, 0u);
  EXPECT_LT(worst_b, worst_a);
  a.est->smoother().refine(20, 1e-5, 0.0);
  b.est->smoother().refine(20, 1e-5, 0.0);
  const Diff d = compare(a.est->smoother().estimate(), b.est->smoother().estimate(), a.est->numNodes());
  EXPECT_LT(d.pos_rms_m, 5e-5);
  EXPECT_LT(d.rot_rms_deg, 5e-3);
}

TEST(IncrementalSmoother, AWildfireGroupWaitsOnceWhateverTheBudgetLeaves) {
  // A 60 s flight whose ranges stop after 45 s (as V1_01's do before its end), with the default wildfire budget.
  // The budget leaves groups to later updates; each must wait once, however often its parent changes again (a
  // solve reads the current solution of its separator: one serves every request made before it). Held once each,
  // the backlog never outgrows the graph, and every update keeps to the budget.
  EstimatorParams p;
  p.base_stations = til::testing::paperPositions(4);
  const size_t budget = size_t(p.smoother.backsubstitute_max_groups);
  ASSERT_GT(budget, 0u);
  const double duration = 60.0, ranged = 45.0;
  const auto flight = til::testing::simulateFlight(duration, 1.0, Vec3(0.002, -0.003, 0.001), Vec3(0.05, -0.03, 0.02), 11);
  const auto ranges = til::testing::simulateRanges(ranged, 5.0, p.base_stations, 0.7, 12);
  Estimator est(p);
  NavState x0;
  x0.pose = til::testing::simPose(0.0);
  x0.v_world = til::testing::simVelocity(0.0);
  est.initialize(x0);
  til::pipeline::EpochSequencer grid(p.grid());
  grid.start(0.0);
  size_t ri = 0, updates = 0, over = 0, repeated = 0, outgrown = 0, most_pending = 0;
  for (const auto& s : flight.imu) {
    while (ri < ranges.size() && ranges[ri].t_s <= s.t_s) grid.addRange(ranges[ri++]);
    for (const auto& e : grid.addImu(s)) {
      const UpdateResult r = est.addEpoch(e).result;
      ++updates;
      over += r.backsubstituted_groups > r.reeliminated_groups + budget;
      std::vector<Key> pending = est.smoother().pendingSolves();
      most_pending = std::max(most_pending, pending.size());
      outgrown += pending.size() > est.smoother().numGroups();
      std::sort(pending.begin(), pending.end());
      repeated += std::adjacent_find(pending.begin(), pending.end()) != pending.end();
    }
  }
  ASSERT_GT(updates, 550u);
  EXPECT_GT(most_pending, 0u);  // the budget did leave groups to later updates (else nothing is tested)
  EXPECT_EQ(over, 0u);
  EXPECT_EQ(repeated, 0u);
  EXPECT_EQ(outgrown, 0u);
}

TEST(IncrementalSmoother, SurvivesTwoBaseStationsAndATightIntegrationCovariance) {
  // 2 BSs leave directions unobservable from ranges; a 1e-8 integration sigma makes the IMU factors nearly rigid
  // (GTSAM's Cholesky iSAM2 throws IndeterminantLinearSystemException on such input).
  EstimatorParams p;
  p.imu.integration_sigma = 1e-8;
  FlightRun run = runFlight(20.0, 2, 0.7, p);
  ASSERT_FALSE(run.updates.empty());
  size_t failed = 0;
  for (const auto& u : run.updates) failed += u.result.status == UpdateStatus::kFailed;
  EXPECT_EQ(failed, 0u);
  for (const auto& s : run.est->smoothed()) {
    ASSERT_TRUE(s.pose.p_body_in_world.allFinite());
    ASSERT_TRUE(s.pose.R_world_body.allFinite());
  }
  // Still a bounded trajectory: with 2 BSs the position along the circle about the BS1-BS2 axis is unobservable
  // from ranges (the paper's 2-BS rows reach metres); the IMU and the priors keep it within 10 m over 20 s.
  const auto sm = run.est->smoothed();
  EXPECT_LT((sm.back().pose.p_body_in_world - til::testing::simPose(sm.back().t_s).p_body_in_world).norm(), 10.0);
}

TEST(IncrementalSmoother, DampsASingularFrontalBlockInsteadOfThrowing) {
  // A velocity variable with no factor at all: its information block is exactly zero.
  IncrementalSmoother sm;
  Values v;
  v.insert(V(0), Variable::vec3(Vec3(1, 2, 3)));
  UpdateResult r;
  ASSERT_NO_THROW(r = sm.update({}, v));
  EXPECT_EQ(r.status, UpdateStatus::kDamped);
  EXPECT_GT(r.damped_groups, 0u);
  EXPECT_TRUE(sm.estimate(V(0)).x.allFinite());
  EXPECT_THROW(sm.update({}, v), std::invalid_argument);  // the key exists already
}

TEST(IncrementalSmoother, MarginalCovarianceAtTheEndOfALongPath) {
  // A 20,000-node chain of scalars (prior N(0, 1) on the first, random walk 0.1 per step), one update per node, like
  // a long-lived variable below a long trajectory. The first variable's covariance walks every group up to the root.
  // Asked on a thread with a 256 KiB stack: a walk that used the stack per group (a recursion) overflows it by far
  // at this depth. Closed forms: Var(x_0) = 1 (nothing after it informs it), Var(x_N) = 1 + N 0.1^2.
  constexpr int kN = 20000;
  IncrementalSmoother sm;
  {
    Values v;
    v.insert(RB(0, 1), Variable::scalar(0.0));
    FactorList f{std::make_shared<PriorFactor>(RB(0, 1), Variable::scalar(0.0), VecX::Constant(1, 1.0))};
    sm.update(f, v);
  }
  for (int i = 1; i <= kN; ++i) {
    Values v;
    v.insert(RB(i, 1), Variable::scalar(0.0));
    sm.update({std::make_shared<GaussMarkovFactor>(GaussMarkovFactor::randomWalk(RB(i - 1, 1), RB(i, 1), 0.1, 1.0))}, v);
  }
  struct Job {
    const IncrementalSmoother* sm;
    double var_first = NAN, var_last = NAN;
    std::string error;
  } job;
  job.sm = &sm;
  pthread_attr_t attr;
  ASSERT_EQ(pthread_attr_init(&attr), 0);
  ASSERT_EQ(pthread_attr_setstacksize(&attr, 256 * 1024), 0);
  pthread_t th;
  ASSERT_EQ(pthread_create(&th, &attr, [](void* p) -> void* {
              auto* j = static_cast<Job*>(p);
              try {
                j->var_first = j->sm->marginalCovariance(RB(0, 1))(0, 0);
                j->var_last = j->sm->marginalCovariance(RB(kN, 1))(0, 0);
              } catch (const std::exception& e) {
                j->error = e.what();
              }
              return nullptr;
            }, &job), 0);
  ASSERT_EQ(pthread_join(th, nullptr), 0);
  pthread_attr_destroy(&attr);
  ASSERT_TRUE(job.error.empty()) << job.error;
  // Tolerances: the chain's Cholesky factors are exact to rounding; 20,000 steps of it leave ~1e-12 relative.
  EXPECT_NEAR(job.var_first, 1.0, 1e-9);
  EXPECT_NEAR(job.var_last, 1.0 + kN * 0.01, 1e-9 * kN);
}

namespace {

// A linear-Gaussian chain of Vec3 variables with a root Vec3 (like a station) tied to every node: random
// positive-definite pairwise factors (MarginalFactor is a linear factor on Vec3s). Linear, so marginalising the old
// nodes loses nothing: the bounded smoother's solution of what it keeps equals the full smoother's.
struct LinearChain {
  std::mt19937_64 rng{7};
  std::normal_distribution<double> n01{0.0, 1.0};
  MatX randomInformation(int n) {
    MatX A(n + 2, n);
    for (int i = 0; i < A.rows(); ++i)
      for (int j = 0; j < n; ++j) A(i, j) = n01(rng);
    return A.transpose() * A;
  }
  VecX randomVector(int n) {
    VecX g(n);
    for (int i = 0; i < n; ++i) g[i] = n01(rng);
    return g;
  }
  FactorPtr factor(std::vector<Key> keys) {
    std::vector<Variable> x0(keys.size(), Variable::vec3(Vec3::Zero()));
    const int n = 3 * int(keys.size());
    return std::make_shared<MarginalFactor>(keys, x0, randomInformation(n), randomVector(n));
  }
  /// The first update of a chain over a root variable, given to both smoothers: V(0) and root, a factor on each.
  void start(Key root, IncrementalSmoother& a, IncrementalSmoother& b) {
    Values v;
    v.insert(root, Variable::vec3(Vec3::Zero()));
    v.insert(V(0), Variable::vec3(Vec3::Zero()));
    const FactorList f{factor({V(0)}), factor({root})};
    a.update(f, v, {root});
    b.update(f, v, {root});
  }
  /// Node k, linked to node k - 1 and to the root, given to both smoothers; b's result.
  UpdateResult advance(int k, Key root, IncrementalSmoother& a, IncrementalSmoother& b) {
    Values v;
    v.insert(V(k), Variable::vec3(Vec3::Zero()));
    const FactorList f{factor({V(k - 1), V(k)}), factor({V(k), root})};
    a.update(f, v);
    return b.update(f, v);
  }
};

}  // namespace

TEST(IncrementalSmoother, ADeepReEliminationRelinearisesWhatItReaches) {
  // A linear chain of 62 nodes, relinearised within 10 groups of the newest (deep: only past 3 x 0.1). A pull on
  // the newest node shifts the whole chain by 0.2: the newest ten are relinearised, the deep ones keep their delta
  // (0.2 < 0.3). A late factor on node 20 then makes an update re-eliminate every group from node 20's up anyway:
  // the variables whose factors all lie in those groups (nodes 21 and newer; node 20's link to node 19 is in node
  // 19's group) are relinearised in that update at the normal threshold, the older ones keep their linearisation
  // point. The problem is linear, so
  // the estimate is the unbudgeted smoother's to rounding (1e-9) whatever was relinearised.
  SmootherParams p, unlimited;
  p.relinearize_threshold = unlimited.relinearize_threshold = 0.1;
  p.relinearize_max_depth = 10;
  p.relinearize_deep_factor = 3.0;
  unlimited.relinearize_max_depth = 0;
  p.wildfire_threshold = unlimited.wildfire_threshold = 0.0;
  p.backsubstitute_max_groups = unlimited.backsubstitute_max_groups = 0;
  IncrementalSmoother s(p), ref(unlimited);
  const MatX I3 = MatX::Identity(3, 3);
  auto pull = [&](Key k, const Vec3& to, double w) {  // 1/2 w |x - to|^2
    return std::make_shared<MarginalFactor>(std::vector<Key>{k}, std::vector<Variable>{Variable::vec3(Vec3::Zero())},
                                            w * I3, VecX(w * to));
  };
  auto link = [&](Key a, Key b) {  // 1/2 w |x_b - x_a|^2, stiff
    MatX H(6, 6);
    H << I3, -I3, -I3, I3;
    return std::make_shared<MarginalFactor>(std::vector<Key>{a, b},
                                            std::vector<Variable>(2, Variable::vec3(Vec3::Zero())), 1e4 * H,
                                            VecX::Zero(6));
  };
  auto both = [&](const FactorList& f, const Values& v) {
    ref.update(f, v);
    return s.update(f, v);
  };
  for (int k = 0; k < 62; ++k) {
    Values v;
    v.insert(V(k), Variable::vec3(Vec3::Zero()));
    FactorList f{k == 0 ? pull(V(0), Vec3::Zero(), 1e-2) : link(V(k - 1), V(k))};
    if (k == 59) f.push_back(pull(V(59), Vec3(0.2, 0.0, 0.0), 1e4));
    if (k < 61) {
      both(f, v);
      continue;
    }
    // Before the late factor: the deep nodes hold their shift as a delta past the normal threshold.
    const Values lin_before = s.linearizationPoint();
    int deep_with_delta = 0;
    for (int i = 0; i < 45; ++i)
      deep_with_delta += (s.estimate(V(i)).x - lin_before.at(V(i)).x).lpNorm<Eigen::Infinity>() >= 0.1;
    EXPECT_EQ(deep_with_delta, 45);
    f.push_back(pull(V(20), Vec3(0.2, 0.05, 0.0), 1.0));  // late, on a deep node
    const UpdateResult r = both(f, v);
    EXPECT_GE(r.reeliminated_groups, size_t(61 - 20 + 1));
    EXPECT_GE(r.relinearized_variables, size_t(45 - 21));
    for (int i = 0; i < 45; ++i) {
      const bool moved = (s.linearizationPoint().at(V(i)).x - lin_before.at(V(i)).x).norm() > 0.1;
      EXPECT_EQ(moved, i >= 21) << "node " << i;
    }
  }
  s.backsubstituteAll();
  ref.backsubstituteAll();
  for (int i = 0; i < 62; ++i) EXPECT_LT((s.estimate(V(i)).x - ref.estimate(V(i)).x).norm(), 1e-9) << "node " << i;
}

namespace {
// r = sum_i J_i x_i + c over Vec3 keys, counting the linearisations (evaluate() asked for Jacobians).
class CountingLinearFactor : public Factor {
 public:
  CountingLinearFactor(std::vector<Key> keys, int* linearisations)
      : Factor(keys, MatX::Identity(3, 3)), count_(linearisations) {}
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override {
    VecX r = Vec3(0.1, -0.2, 0.3);
    for (size_t i = 0; i < keys_.size(); ++i) r += (1.0 + double(i)) * x.at(keys_[i]).x.head<3>();
    if (J) {
      ++*count_;
      J->assign(keys_.size(), MatX());
      for (size_t i = 0; i < keys_.size(); ++i) (*J)[i] = (1.0 + double(i)) * MatX::Identity(3, 3);
    }
    return r;
  }

 private:
  int* count_;
};
}  // namespace

TEST(IncrementalSmoother, TheBoundedModeKeepsTheLinearisationsOfItsWholeWindow) {
  // A window of 100 groups, deeper than the 60 newest groups whose linearisations the full smoother keeps. A late
  // factor on the window's oldest node re-eliminates all of it; nothing is relinearised (the threshold is out of
  // reach), so that update linearises the new factor only: every other factor of the window is at its cached
  // linearisation point. (Without the cache for the whole window, the 40 oldest groups' 80 factors again.)
  SmootherParams p;
  p.window_groups = 100;
  p.relinearize_threshold = 1e9;
  IncrementalSmoother sm(p);
  int linearisations = 0;
  const auto factor = [&](std::vector<Key> keys) {
    return std::make_shared<CountingLinearFactor>(keys, &linearisations);
  };
  const Key root = L(1);
  {
    Values v;
    v.insert(root, Variable::vec3(Vec3::Zero()));
    v.insert(V(0), Variable::vec3(Vec3::Zero()));
    sm.update({factor({V(0)}), factor({root})}, v, {root});
  }
  const int n = 150;
  for (int k = 1; k < n; ++k) {
    Values v;
    v.insert(V(k), Variable::vec3(Vec3::Zero()));
    ASSERT_EQ(sm.update({factor({V(k - 1), V(k)}), factor({V(k), root})}, v).status, UpdateStatus::kOk);
  }
  const Key oldest = V(n - p.window_groups);
  ASSERT_TRUE(sm.exists(oldest));
  ASSERT_FALSE(sm.exists(V(n - p.window_groups - 1)));
  linearisations = 0;
  const UpdateResult r = sm.update({factor({oldest})}, Values());
  EXPECT_GE(r.reeliminated_groups, size_t(p.window_groups));
  EXPECT_EQ(r.relinearized_variables, 0u);
  EXPECT_EQ(linearisations, 1);
}

namespace {
// A height above a floor: r = w (x.z - f - h) over a Vec3 node and a scalar floor, linear; it records the floor
// value of its first linearisation (evaluate() asked for Jacobians).
class FloorHeightFactor : public Factor {
 public:
  FloorHeightFactor(Key node, Key floor, double h, double* first_floor)
      : Factor({node, floor}, MatX::Constant(1, 1, 10.0)), h_(h), first_(first_floor) {}
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override {
    const double f = x.at(keys_[1]).x[0];
    if (J) {
      if (std::isnan(*first_)) *first_ = f;
      J->resize(2);
      (*J)[0] = MatX::Zero(1, 3);
      (*J)[0](0, 2) = 1.0;
      (*J)[1] = MatX::Constant(1, 1, -1.0);
    }
    return VecX::Constant(1, x.at(keys_[0]).x[2] - f - h_);
  }

 private:
  double h_;
  double* first_;
};
}  // namespace

TEST(IncrementalSmoother, ARootVariableIsRelinearisedPerFactorWithoutReEliminatingTheGraph) {
  // A chain of 150 nodes, each 1 m above a floor level (a root variable) and held at a height that rises by
  // 1 cm a node: the floor's estimate rises with it, past the 0.1 threshold every ten nodes. Relinearised as any
  // variable (root_relinearize_per_factor false), each time every height factor and every group goes again. Per
  // factor, the floor keeps its linearisation point; the factors linearised after its estimate moved are
  // linearised at that estimate (within the threshold of it), and no update re-eliminates more than the newest
  // two groups and the root. The problem is linear, so both end at the same estimate (to rounding, 1e-9).
  SmootherParams p, ref_p;
  p.wildfire_threshold = ref_p.wildfire_threshold = 0.0;
  p.backsubstitute_max_groups = ref_p.backsubstitute_max_groups = 0;
  ref_p.root_relinearize_per_factor = false;
  ASSERT_TRUE(p.root_relinearize_per_factor);  // the default
  IncrementalSmoother s(p), ref(ref_p);
  // The floor at each height factor's first linearisation (ours; the reference's).
  std::vector<double> floors(150, NAN), ref_floors(150, NAN);
  const MatX I3 = MatX::Identity(3, 3);
  auto pull = [&](Key k, const Vec3& to, double w) {  // 1/2 w |x - to|^2
    return std::make_shared<MarginalFactor>(std::vector<Key>{k}, std::vector<Variable>{Variable::vec3(Vec3::Zero())},
                                            w * I3, VecX(w * to));
  };
  const Key floor = L(7);
  size_t worst = 0, ref_worst = 0;
  std::vector<double> estimate_before;  // the floor's estimate before each update
  int moved = 0;  // height factors first linearised away from the floor's linearisation point
  for (int k = 0; k < 150; ++k) {
    // Each node starts at its height and is held there stiffly (the heights move it by under 1 %).
    const Vec3 at(0.0, 0.0, 1.0 + 0.01 * k);
    Values v;
    v.insert(V(k), Variable::vec3(at));
    FactorList f{pull(V(k), at, 1e4)}, rf = f;
    std::vector<Key> roots;
    if (k == 0) {
      v.insert(floor, Variable::scalar(0.0));
      roots.push_back(floor);
      auto prior = std::make_shared<MarginalFactor>(std::vector<Key>{floor},
                                                    std::vector<Variable>{Variable::scalar(0.0)},
                                                    MatX::Constant(1, 1, 1e-4), VecX::Zero(1));
      f.push_back(prior);
      rf.push_back(prior);
    } else {
      auto link = std::make_shared<MarginalFactor>(std::vector<Key>{V(k - 1), V(k)},
                                                   std::vector<Variable>(2, Variable::vec3(Vec3::Zero())),
                                                   (MatX(6, 6) << I3, -I3, -I3, I3).finished(), VecX::Zero(6));
      f.push_back(link);
      rf.push_back(link);
    }
    f.push_back(std::make_shared<FloorHeightFactor>(V(k), floor, 1.0, &floors[k]));
    rf.push_back(std::make_shared<FloorHeightFactor>(V(k), floor, 1.0, &ref_floors[k]));
    estimate_before.push_back(k == 0 ? 0.0 : s.estimate(floor).x[0]);
    const UpdateResult r = s.update(f, v, roots), rr = ref.update(rf, v, roots);
    ASSERT_EQ(r.status, UpdateStatus::kOk);
    // This update's new height factor: linearised at most 0.1 (the threshold) from the floor's estimate before it.
    EXPECT_LE(std::abs(floors[k] - estimate_before.back()), p.relinearize_threshold + 1e-12) << "node " << k;
    moved += floors[k] != 0.0;
    if (k > 0) worst = std::max(worst, r.reeliminated_groups);
    ref_worst = std::max(ref_worst, rr.reeliminated_groups);
  }
  EXPECT_LE(worst, 3u);
  EXPECT_GE(ref_worst, 100u);
  EXPECT_GT(moved, 100);
  EXPECT_GT(s.estimate(floor).x[0], 0.5);           // it moved (to about 1.5 + 0.01 k - 1, k up to 149)
  EXPECT_EQ(s.linearizationPoint().at(floor).x[0], 0.0);  // its linearisation point did not
  EXPECT_GT(ref.linearizationPoint().at(floor).x[0], 0.5);
  s.backsubstituteAll();
  ref.backsubstituteAll();
  for (int i = 0; i < 150; ++i) EXPECT_LT((s.estimate(V(i)).x - ref.estimate(V(i)).x).norm(), 1e-9) << "node " << i;
  EXPECT_LT(std::abs(s.estimate(floor).x[0] - ref.estimate(floor).x[0]), 1e-9);
  // refine() relinearises the floor as any variable: its point is then its estimate.
  s.refine(5, 1e-6, 0.0);
  EXPECT_LT(std::abs(s.linearizationPoint().at(floor).x[0] - ref.estimate(floor).x[0]), 1e-6);
}

TEST(IncrementalSmoother, NoUpdateRelinearisesAVariableBeyondTheMaximumReach) {
  // A linear chain of 80 nodes; a stiff pull on the newest shifts the whole chain by 0.5, past the deep threshold
  // (3 x 0.1) of every node. Without a reach limit, the deep nodes are relinearised as their deltas catch up, and
  // the re-eliminations reach the oldest node. With relinearize_max_reach = 20, no update re-eliminates more than
  // the newest 20 groups and the root; the older nodes keep their linearisation point until refine(). The problem
  // is linear: both estimates are the same (to rounding, 1e-9) before and after.
  SmootherParams p, ref_p;
  p.relinearize_max_depth = ref_p.relinearize_max_depth = 10;
  p.wildfire_threshold = ref_p.wildfire_threshold = 0.0;
  p.relinearize_max_reach = 20;
  ref_p.relinearize_max_reach = 0;
  IncrementalSmoother s(p), ref(ref_p);
  const MatX I3 = MatX::Identity(3, 3);
  auto pull = [&](Key k, const Vec3& to, double w) {
    return std::make_shared<MarginalFactor>(std::vector<Key>{k}, std::vector<Variable>{Variable::vec3(Vec3::Zero())},
                                            w * I3, VecX(w * to));
  };
  size_t worst = 0, ref_worst = 0;
  const int n = 80;
  for (int k = 0; k < n + 40; ++k) {
    Values v;
    FactorList f;
    if (k < n) {
      v.insert(V(k), Variable::vec3(Vec3::Zero()));
      if (k == 0) f.push_back(pull(V(0), Vec3::Zero(), 1e-2));
      else
        f.push_back(std::make_shared<MarginalFactor>(std::vector<Key>{V(k - 1), V(k)},
                                                     std::vector<Variable>(2, Variable::vec3(Vec3::Zero())),
                                                     1e4 * (MatX(6, 6) << I3, -I3, -I3, I3).finished(),
                                                     VecX::Zero(6)));
      if (k == n - 1) f.push_back(pull(V(k), Vec3(0.5, 0.0, 0.0), 1e4));
    }
    // (After the last node, empty updates: the wildfire and the deep relinearisations catch up.)
    const UpdateResult r = s.update(f, v), rr = ref.update(f, v);
    ASSERT_EQ(r.status, UpdateStatus::kOk);
    worst = std::max(worst, r.reeliminated_groups);
    ref_worst = std::max(ref_worst, rr.reeliminated_groups);
  }
  EXPECT_LE(worst, size_t(p.relinearize_max_reach + 1));
  EXPECT_GE(ref_worst, size_t(n - 10));
  int kept = 0;
  for (int i = 0; i < n - p.relinearize_max_reach - 1; ++i) kept += s.linearizationPoint().at(V(i)).x.norm() == 0.0;
  EXPECT_EQ(kept, n - p.relinearize_max_reach - 1);
  s.backsubstituteAll();
  ref.backsubstituteAll();
  for (int i = 0; i < n; ++i) EXPECT_LT((s.estimate(V(i)).x - ref.estimate(V(i)).x).norm(), 1e-9) << "node " << i;
  EXPECT_GT(s.estimate(V(0)).x.x(), 0.45);
  s.refine(5, 1e-6, 0.0);
  EXPECT_GT(s.linearizationPoint().at(V(0)).x.x(), 0.45);
}

TEST(IncrementalSmoother, BoundedModeOnALinearProblemKeepsTheFullSolutionOfTheWindow) {
  // 300 nodes, a window of 20 groups: after every update the newest node's estimate and its marginal covariance
  // are those of the full smoother (to rounding: 1e-9 relative, the two factorisations sum in different orders),
  // the smoother holds at most window + 1 (root) variables, and each marginalised variable is handed out once,
  // with the full smoother's estimate of it at that time.
  SmootherParams full_p, bounded_p;
  full_p.wildfire_threshold = bounded_p.wildfire_threshold = 0.0;  // exact back-substitution in both
  bounded_p.window_groups = 20;
  IncrementalSmoother full(full_p), bounded(bounded_p);
  LinearChain chain;
  const Key root = L(1);
  chain.start(root, full, bounded);
  std::map<Key, int> handed_out;
  double worst_est = 0.0, worst_cov = 0.0, worst_marg = 0.0;
  for (int k = 1; k < 300; ++k) {
    const UpdateResult r = chain.advance(k, root, full, bounded);
    ASSERT_EQ(r.status, UpdateStatus::kOk);
    ASSERT_LE(bounded.numVariables(), size_t(bounded_p.window_groups) + 1);
    for (const auto& kv : bounded.marginalized()) {
      ++handed_out[kv.first];
      worst_marg = std::max(worst_marg, (kv.second.x - full.estimate(kv.first).x).norm() /
                                            (1.0 + full.estimate(kv.first).x.norm()));
      EXPECT_FALSE(bounded.exists(kv.first));
    }
    const Vec3 xf = full.estimate(V(k)).x.head<3>(), xb = bounded.estimate(V(k)).x.head<3>();
    worst_est = std::max(worst_est, (xf - xb).norm() / (1.0 + xf.norm()));
    const MatX Pf = full.jointMarginalCovariance({V(k), root}), Pb = bounded.jointMarginalCovariance({V(k), root});
    worst_cov = std::max(worst_cov, (Pf - Pb).norm() / Pf.norm());
  }
  EXPECT_LT(worst_est, 1e-9);
  EXPECT_LT(worst_cov, 1e-9);
  EXPECT_LT(worst_marg, 1e-9);
  EXPECT_EQ(handed_out.size(), size_t(300 - bounded_p.window_groups));
  for (const auto& kv : handed_out) EXPECT_EQ(kv.second, 1) << keyToString(kv.first);
  EXPECT_FALSE(handed_out.count(root));
  // The root's estimate is the full one's too, and so is the newest after a full back-substitution.
  EXPECT_LT((full.estimate(root).x - bounded.estimate(root).x).norm(), 1e-9 * (1.0 + full.estimate(root).x.norm()));
  // What is kept: the window's 2 factors per node but the oldest's link to the node before it (that one went with
  // the marginalised node), the one marginal factor that replaced everything older, and the root's prior.
  EXPECT_EQ(bounded.numFactors(), size_t(2 * bounded_p.window_groups - 1 + 1 + 1));
  EXPECT_EQ(bounded.numGroups(), size_t(bounded_p.window_groups + 1));
}

TEST(IncrementalSmoother, AWindowThatIsOverComesBackAFewGroupsPerUpdate) {
  // A window lifted for the first 120 updates (window_groups 0, as a heading search's hypothesis has it), then set
  // to 20 with at most 3 groups marginalised per update: the excess of 100 groups goes 2 per update (3 out, 1 in),
  // no update marginalises more than 3, and from the 51st update after it on the window holds. On a linear problem the
  // marginalisation is exact, so the newest estimate is the full smoother's all along (1e-9 relative: the two
  // factorisations sum in different orders), and each marginalised variable is handed out once.
  SmootherParams full_p, bounded_p;
  full_p.wildfire_threshold = bounded_p.wildfire_threshold = 0.0;  // exact back-substitution in both
  IncrementalSmoother full(full_p), bounded(bounded_p);
  LinearChain chain;
  const Key root = L(1);
  chain.start(root, full, bounded);
  std::map<Key, int> handed_out;
  double worst_est = 0.0;
  size_t most = 0;
  std::vector<size_t> groups;  // non-root groups after each update once the window is set
  for (int k = 1; k < 300; ++k) {
    if (k == 121) {
      ASSERT_EQ(bounded.numGroups(), 121u + 1u);  // every node's group and the root's
      bounded_p.window_groups = 20;
      bounded_p.marginalize_max_groups = 3;
      bounded.setParams(bounded_p);
    }
    const UpdateResult r = chain.advance(k, root, full, bounded);
    ASSERT_EQ(r.status, UpdateStatus::kOk);
    most = std::max(most, r.marginalized_groups);
    if (k >= 121) groups.push_back(bounded.numGroups() - 1);
    for (const auto& kv : bounded.marginalized()) ++handed_out[kv.first];
    const Vec3 xf = full.estimate(V(k)).x.head<3>(), xb = bounded.estimate(V(k)).x.head<3>();
    worst_est = std::max(worst_est, (xf - xb).norm() / (1.0 + xf.norm()));
  }
  EXPECT_LT(worst_est, 1e-9);
  EXPECT_EQ(most, 3u);
  ASSERT_EQ(groups.size(), 179u);
  for (size_t i = 0; i < groups.size(); ++i)
    EXPECT_EQ(long(groups[i]), std::max<long>(20, 121 - 2 * (long(i) + 1))) << "update " << 121 + i;
  EXPECT_EQ(handed_out.size(), size_t(300 - 20));
  for (const auto& kv : handed_out) EXPECT_EQ(kv.second, 1) << keyToString(kv.first);
  // 1 would hold a window that is over as it is: refused.
  SmootherParams one;
  one.marginalize_max_groups = 1;
  EXPECT_FALSE(one.validate().empty());
}

TEST(IncrementalSmoother, BoundedModeOnAFlightStaysCloseToTheFullSmootherAndBoundsItsSize) {
  // The nonlinear case: the estimator's graph over a 60 s flight (600 nodes), a window of 100 nodes. Marginalising
  // fixes the old nodes' linearisation (their relinearisation after they left the window is lost), so the newest
  // node differs from the full smoother's by the linearisation error only: under 1 cm at worst (the ranges' sigma
  // is 18 cm; the full run's own online error is tens of cm), and the final estimates of the window agree to 1 cm.
  EstimatorParams bounded;
  bounded.smoother.window_groups = 100;
  FlightRun a = runFlight(60.0, 5, 0.18), b = runFlight(60.0, 5, 0.18, bounded);
  ASSERT_EQ(a.updates.size(), b.updates.size());
  double worst = 0.0;
  size_t marginalized = 0;
  for (size_t i = 0; i < a.updates.size(); ++i) {
    worst = std::max(worst, (a.updates[i].newest.pose.p_body_in_world - b.updates[i].newest.pose.p_body_in_world).norm());
    marginalized += b.updates[i].result.marginalized_groups;
  }
  EXPECT_LT(worst, 0.01);
  EXPECT_EQ(marginalized, a.updates.size() + 1 - 100);  // every node but the window's (node 0 included)
  EXPECT_LE(b.est->smoother().numGroups(), 101u);        // the window and the root group
  EXPECT_LT(b.est->smoother().numVariables(), a.est->smoother().numVariables() / 4);
}

TEST(Estimator, TheRefinementOfABoundedRunWithHistorySolvesTheWholeFlight) {
  // A 40 s flight (400 nodes), a 5 s window (50 nodes). With refine_history the final refinement solves every
  // factor of the flight from the estimates the nodes left with: the full smoother's refined estimate, up to the
  // two refinements' stopping rules (nothing moves by 1e-5). Without it, a node that left keeps its estimate of
  // then, which the ranges that came after it would have moved.
  EstimatorParams bounded;
  bounded.smoother_window_s = 5.0;
  FlightRun full = runFlight(40.0, 5, 0.18), hist = runFlight(40.0, 5, 0.18, bounded);
  bounded.refine_history = false;
  FlightRun window = runFlight(40.0, 5, 0.18, bounded);
  const size_t n = full.est->numNodes();
  ASSERT_GT(n, 350u);
  ASSERT_EQ(hist.est->firstLiveNode(), n - 50);
  ASSERT_EQ(hist.est->rangesAttached(), full.est->rangesAttached());  // the same factors: nothing gated here
  const std::vector<NavState> before = hist.est->smoothed();
  EXPECT_GE(full.est->refine(10), 1);
  EXPECT_GE(hist.est->refine(10), 1);
  EXPECT_GE(window.est->refine(10), 1);
  const auto rms = [&](const std::vector<NavState>& a, const std::vector<NavState>& b, size_t from, size_t to) {
    double s = 0.0;
    for (size_t i = from; i < to; ++i) s += (a[i].pose.p_body_in_world - b[i].pose.p_body_in_world).squaredNorm();
    return std::sqrt(s / double(to - from));
  };
  const auto f = full.est->smoothed(), h = hist.est->smoothed(), w = window.est->smoothed();
  ASSERT_EQ(h.size(), n);
  ASSERT_EQ(w.size(), n);
  for (size_t i = 0; i < n; ++i) ASSERT_EQ(h[i].t_s, f[i].t_s);
  const double hist_err = rms(h, f, 0, n), window_err = rms(w, f, 0, n - 50), moved = rms(h, before, 0, n - 50);
  std::printf("against the full smoother: %.2e m RMS with the history refined, %.2e m without; the refinement "
              "moved the old nodes by %.2e m RMS\n", hist_err, window_err, moved);
  // Both refinements stop once nothing moves by 1e-5 (m, rad): they agree to about that; measured 2.4e-7 m.
  EXPECT_LT(hist_err, 1e-5);
  // The premise: the ranges after a node left the window move it by centimetres (measured 2.9 cm RMS), which
  // the window alone cannot give back and the history's refinement does.
  EXPECT_GT(window_err, 5e-3);
  EXPECT_GT(moved, 5e-3);
  // Every output reads the whole flight's solution: one verdict per range, a clock-free run's empty clocks.
  EXPECT_EQ(hist.est->rangeVerdicts().size(), hist.est->rangesAttached());
  EXPECT_TRUE(hist.est->clockEstimates().empty());
}

TEST(Estimator, BoundedModeHandsOutEveryNodeOnceAndKeepsACompactHistory) {
  // smoother_window_s = 10 at 10 Hz: a window of 100 nodes. With keep_history the run's outputs are those of a full
  // run in shape (every node in smoothed(), a verdict per range); without it only the window's are kept, and the
  // callback has had every other node once, in order, with the state smoothed() had for it when it left.
  EstimatorParams p;
  p.smoother_window_s = 10.0;
  ASSERT_EQ(p.smootherParams().window_groups, 100);
  std::vector<NavState> handed, handed_nohist;
  FlightRun a = runFlight(40.0, 5, 0.18, p, 1.0, [&](Estimator& e) { e.onMarginalized([&](const NavState& s) { handed.push_back(s); }); });
  p.keep_history = false;
  FlightRun b = runFlight(40.0, 5, 0.18, p, 1.0,
                          [&](Estimator& e) { e.onMarginalized([&](const NavState& s) { handed_nohist.push_back(s); }); });
  const size_t n = a.est->numNodes();
  ASSERT_GT(n, 300u);
  EXPECT_EQ(a.est->firstLiveNode(), n - 100);
  ASSERT_EQ(handed.size(), n - 100);
  for (size_t i = 0; i + 1 < handed.size(); ++i) ASSERT_LT(handed[i].t_s, handed[i + 1].t_s);
  const auto sa = a.est->smoothed(), sb = b.est->smoothed();
  ASSERT_EQ(sa.size(), n);
  ASSERT_EQ(sb.size(), 100u);
  for (size_t i = 0; i < handed.size(); ++i) {
    EXPECT_EQ(sa[i].t_s, handed[i].t_s);
    EXPECT_EQ((sa[i].pose.p_body_in_world - handed[i].pose.p_body_in_world).norm(), 0.0);
  }
  // The same estimates whether the history is kept or not.
  ASSERT_EQ(handed_nohist.size(), handed.size());
  for (size_t i = 0; i < handed.size(); ++i)
    EXPECT_EQ((handed_nohist[i].pose.p_body_in_world - handed[i].pose.p_body_in_world).norm(), 0.0);
  for (size_t i = 0; i < 100; ++i) EXPECT_EQ(sb[i].t_s, sa[n - 100 + i].t_s);
  // Without history not even the node times stay: those of the window only.
  EXPECT_EQ(b.est->numNodes(), n);
  EXPECT_EQ(b.est->nodeTime(n - 100), sa[n - 100].t_s);
  EXPECT_THROW(b.est->nodeTime(n - 101), std::out_of_range);
  EXPECT_EQ(a.est->nodeTime(0), sa[0].t_s);
  // One verdict per range given (none gated here: Gaussian ranges), the window's ranges only without history.
  EXPECT_EQ(a.est->rangeVerdicts().size(), a.est->rangesAttached());
  EXPECT_EQ(b.est->rangesAttached(), a.est->rangesAttached());
  EXPECT_LT(b.est->rangeVerdicts().size(), a.est->rangesAttached() / 3);
  EXPECT_EQ(b.est->rangeVerdicts().size(), b.est->attachedRanges().size());
  for (const auto& nr : b.est->attachedRanges()) EXPECT_GE(nr.first, b.est->firstLiveNode());
}
