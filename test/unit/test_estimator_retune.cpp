// Runtime reconfiguration of the graph estimator (Estimator::retune, used by estimator_node's dynamic_reconfigure
// server): a bad value is refused with its field named and leaves the estimator as it was; a good set changes the
// four runtime fields, and only those, and takes effect on the next epochs.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>

#include "helpers/sim_flight.h"
#include "helpers/stations.h"
#include "toa_imu_localization/estimation/estimator.h"
#include "toa_imu_localization/input/input_sequencer.h"

using til::NavState;
using til::pipeline::Estimator;
using til::pipeline::EstimatorParams;

namespace {

// A seeded synthetic flight, fed epoch by epoch; between(t) runs it up to time t.
struct FlightFeed {
  til::testing::SimFlight flight;
  std::vector<til::RangeMeasurement> ranges;
  std::unique_ptr<Estimator> est;
  std::unique_ptr<til::pipeline::EpochSequencer> grid;
  size_t imu_i = 0, range_i = 0;

  explicit FlightFeed(double duration) : flight(til::testing::simulateFlight(duration, 1.0, til::Vec3(0.002, -0.003, 0.001),
                                                                    til::Vec3(0.05, -0.03, 0.02), 11)) {
    EstimatorParams p;
    p.base_stations = til::testing::paperPositions(5);
    ranges = til::testing::simulateRanges(duration, 5.0, p.base_stations, 0.18, 12);
    est = std::make_unique<Estimator>(p);
    NavState x0;
    x0.pose = til::testing::simPose(0.0);
    x0.v_world = til::testing::simVelocity(0.0);
    est->initialize(x0);
    grid = std::make_unique<til::pipeline::EpochSequencer>(p.grid());
    grid->start(0.0);
  }
  void until(double t) {
    for (; imu_i < flight.imu.size() && flight.imu[imu_i].t_s < t; ++imu_i) {
      const auto& s = flight.imu[imu_i];
      while (range_i < ranges.size() && ranges[range_i].t_s <= s.t_s) grid->addRange(ranges[range_i++]);
      for (const auto& e : grid->addImu(s)) est->addEpoch(e);
    }
  }
};

std::string refusal(Estimator& est, const EstimatorParams& p) {
  try {
    est.retune(p);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

void expectSame(const EstimatorParams& a, const EstimatorParams& b) {
  EXPECT_EQ(a.range_robust_kernel, b.range_robust_kernel);
  EXPECT_EQ(a.range_robust_threshold, b.range_robust_threshold);
  EXPECT_EQ(a.range_gate_sigmas, b.range_gate_sigmas);
  EXPECT_EQ(a.range_mixture_nlos_weight, b.range_mixture_nlos_weight);
  EXPECT_EQ(a.range_mixture_nlos_scale, b.range_mixture_nlos_scale);
  EXPECT_EQ(a.range_mixture_nlos_mean_m, b.range_mixture_nlos_mean_m);
  EXPECT_EQ(a.smoother.relinearize_threshold, b.smoother.relinearize_threshold);
}

}  // namespace

TEST(EstimatorRetune, RefusesABadValueNamingItAndChangesNothing) {
  FlightFeed run(4.0);
  run.until(2.0);
  const EstimatorParams before = run.est->params();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  struct Case {
    const char* field;
    std::function<void(EstimatorParams*)> set;
  };
  const std::vector<Case> cases = {
      {"range_robust_kernel", [](EstimatorParams* p) { p->range_robust_kernel = "tukey"; }},
      {"range_robust_threshold", [](EstimatorParams* p) { p->range_robust_threshold = -1.0; }},
      {"range_robust_threshold", [&](EstimatorParams* p) { p->range_robust_threshold = nan; }},
      {"range_mixture_nlos_weight", [](EstimatorParams* p) { p->range_mixture_nlos_weight = 1.0; }},
      {"range_mixture_nlos_scale", [](EstimatorParams* p) { p->range_mixture_nlos_scale = 1.0; }},
      {"range_mixture_nlos_mean_m", [](EstimatorParams* p) { p->range_mixture_nlos_mean_m = -0.1; }},
      {"range_gate_sigmas", [](EstimatorParams* p) { p->range_gate_sigmas = -0.5; }},
      {"range_gate_sigmas", [](EstimatorParams* p) { p->range_gate_sigmas = INFINITY; }},
      {"relinearize_threshold", [](EstimatorParams* p) { p->smoother.relinearize_threshold = 0.0; }},
      {"relinearize_threshold", [&](EstimatorParams* p) { p->smoother.relinearize_threshold = nan; }},
  };
  for (const auto& c : cases) {
    EstimatorParams p = before;
    p.range_gate_sigmas = 4.0;  // a good change beside the bad one: refused too (the set is one)
    c.set(&p);
    const std::string msg = refusal(*run.est, p);
    EXPECT_NE(msg.find(c.field), std::string::npos) << c.field << ": " << msg;
    expectSame(run.est->params(), before);
    EXPECT_EQ(run.est->smoother().params().relinearize_threshold, before.smoother.relinearize_threshold);
  }
  const size_t nodes = run.est->numNodes();
  run.until(4.0);  // the refused sets did not break the estimator
  EXPECT_GT(run.est->numNodes(), nodes);
}

TEST(EstimatorRetune, AppliesTheRuntimeFieldsOnlyAndTheGateActsOnTheNextEpochs) {
  FlightFeed run(8.0);
  run.until(3.0);
  ASSERT_EQ(run.est->rangesGated(), 0u);  // 0.18 m Gaussian ranges against a 6-sigma gate
  EstimatorParams p = run.est->params();
  p.range_robust_kernel = "cauchy";
  p.range_robust_threshold = 2.5;
  // A gate of 1e-3 sigmas refuses every range (the innovation of a 0.18 m range is never 0.2 mm); 10 epochs in a
  // row of that reopens the gate for the next 10 (gate_reopen_epochs), so the count grows but not without bound.
  p.range_gate_sigmas = 1e-3;
  p.smoother.relinearize_threshold = 0.05;
  p.node_rate_hz = 5.0;  // not a runtime field: ignored
  p.prior_pos_sigma_m = 7.0;
  run.est->retune(p);
  EXPECT_EQ(run.est->params().range_robust_kernel, "cauchy");
  EXPECT_EQ(run.est->params().range_robust_threshold, 2.5);
  EXPECT_EQ(run.est->params().range_gate_sigmas, 1e-3);
  EXPECT_EQ(run.est->smoother().params().relinearize_threshold, 0.05);
  EXPECT_EQ(run.est->params().smoother.relinearize_threshold, 0.05);
  EXPECT_EQ(run.est->params().node_rate_hz, EstimatorParams().node_rate_hz);
  EXPECT_EQ(run.est->params().prior_pos_sigma_m, EstimatorParams().prior_pos_sigma_m);
  run.until(6.0);
  EXPECT_GT(run.est->rangesGated(), 0u);
  const size_t gated = run.est->rangesGated();
  p.range_gate_sigmas = 0.0;  // no gate
  run.est->retune(p);
  run.until(8.0);
  EXPECT_EQ(run.est->rangesGated(), gated);
}

TEST(EstimatorRetune, AHeadingSearchLiftsTheWindowOnlyWhenAskedAndARetuneKeepsWhatItLifted) {
  // setSearching(true) lifts the reach always and the window with search_full_smoother; a retune during the
  // search keeps both lifted; setSearching(false) brings back the configured window and reach.
  for (const bool full : {false, true}) {
    EstimatorParams p;
    p.base_stations = til::testing::paperPositions(5);
    p.smoother_window_s = 5.0;
    p.search_full_smoother = full;
    Estimator est(p);
    est.setSearching(true);
    EXPECT_EQ(est.smoother().params().window_groups, full ? 0 : 50);
    EXPECT_EQ(est.smoother().params().relinearize_max_reach, 0);
    EXPECT_TRUE(est.bounded());
    EstimatorParams q = p;
    q.smoother.relinearize_threshold = 0.05;
    est.retune(q);
    EXPECT_EQ(est.smoother().params().window_groups, full ? 0 : 50);
    EXPECT_EQ(est.smoother().params().relinearize_max_reach, 0);
    est.setSearching(false);
    EXPECT_EQ(est.smoother().params().window_groups, 50);
    EXPECT_EQ(est.smoother().params().relinearize_max_reach, p.smoother.relinearize_max_reach);
    EXPECT_EQ(est.smoother().params().relinearize_threshold, 0.05);
  }
}

TEST(EstimatorRetune, KeepsTheBoundedWindow) {
  // The window comes from smoother_window_s, not from the smoother fields a retune copies: a retune of a bounded
  // estimator must leave it bounded (it once set the smoother's parameters without the window, i.e. the full one).
  EstimatorParams p;
  p.base_stations = til::testing::paperPositions(5);
  p.smoother_window_s = 5.0;
  Estimator est(p);
  ASSERT_EQ(est.smoother().params().window_groups, 50);
  EstimatorParams q = p;
  q.smoother.relinearize_threshold = 0.05;
  est.retune(q);
  EXPECT_EQ(est.smoother().params().relinearize_threshold, 0.05);
  EXPECT_EQ(est.smoother().params().window_groups, 50);
}
