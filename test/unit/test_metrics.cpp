// Metrics against hand-computed cases: constant offset, known rotations, known time shift with interpolation,
// exact removal of a rigid transform by alignment, RPE on hand-made drifts, input validation.
#include <gtest/gtest.h>

#include <string>

#include "toa_imu_localization/common/so3.h"
#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/eval/report.h"

using namespace til;
using namespace til::eval;

namespace {

constexpr double kDeg = M_PI / 180.0;
// Exact arithmetic cases still go through sqrt/sin/cos/Log on O(1) numbers: 1e-12 leaves ~1e4 ulps of slack.
constexpr double kExact = 1e-12;

Quat yawQuat(double yaw) { return Quat(Eigen::AngleAxisd(yaw, Vec3::UnitZ())); }

/// Level flight along x at v m/s with yaw rate r rad/s, sampled at rate_hz from t0.
Trajectory line(double v, double r, double rate_hz, double duration_s, double t0 = 100.0) {
  Trajectory tr;
  const int n = static_cast<int>(duration_s * rate_hz + 0.5) + 1;
  for (int k = 0; k < n; ++k) {
    const double t = t0 + k / rate_hz;
    StampedPose p;
    p.t_s = t;
    p.p_body_in_world = Vec3(v * (t - t0), 0.5, 1.0);
    p.q_world_body = yawQuat(r * (t - t0));
    tr.push_back(p);
  }
  return tr;
}

/// A 3D flight with tilt and yaw (the synthetic generator, noise-free), 20 s at 200 Hz.
Trajectory flight3d() {
  auto o = synthetic::FlightOptions::noiseFree();
  o.duration_s = 20.0;
  o.seed = 11;
  return synthetic::generateFlight(o).dataset.groundtruth;
}

std::vector<PosePair> selfPairs(const Trajectory& gt, const Trajectory& est) {
  return associate(est, gt, {Association::kNearest, 1e-9});
}

template <typename Fn>
void expectInvalid(Fn fn, const std::vector<std::string>& needles) {
  try {
    fn();
    ADD_FAILURE() << "no std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    for (const auto& n : needles) EXPECT_NE(std::string(e.what()).find(n), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(Metrics, ConstantOffsetGivesItsNorm) {
  const Trajectory gt = flight3d();
  Trajectory est = gt;
  const Vec3 d(0.3, -0.4, 1.2);  // |d| = 1.3
  for (auto& p : est) p.p_body_in_world += d;
  const auto pairs = selfPairs(gt, est);
  ASSERT_EQ(pairs.size(), gt.size());
  const PositionErrors e = positionErrors(pairs);
  EXPECT_NEAR(e.ate_rmse_m, 1.3, kExact);
  EXPECT_NEAR(e.mean_m, 1.3, kExact);
  EXPECT_NEAR(e.median_m, 1.3, kExact);
  EXPECT_NEAR(e.max_m, 1.3, kExact);
  EXPECT_LT((e.rmse_xyz_m - d.cwiseAbs()).norm(), kExact);
  EXPECT_NEAR(rotationErrors(pairs).rmse_deg, 0.0, kExact);
  // A world-frame offset changes no relative motion; 1e-9 m: differences of ~3 m positions lose ~1e-15 each.
  EXPECT_LT(relativeErrorsByCount(pairs, 1).rmse_trans_m, 1e-9);
  EXPECT_LT(relativeErrorsByTime(pairs, 1.0).rmse_trans_m, 1e-9);
  // Alignment removes it.
  EXPECT_LT(positionErrors(alignSE3(pairs)).ate_rmse_m, 1e-9);  // 1e-9 m: SVD of a 3x3 at double precision
}

TEST(Metrics, PerAxisRmseAndMedianByHand) {
  // Errors (3,0,0), (0,4,0), (0,0,0), (0,0,12): norms 3, 4, 0, 12.
  const Trajectory gt = line(0.0, 0.0, 10.0, 0.3);
  Trajectory est = gt;
  est[0].p_body_in_world += Vec3(3, 0, 0);
  est[1].p_body_in_world += Vec3(0, 4, 0);
  est[3].p_body_in_world += Vec3(0, 0, 12);
  const PositionErrors e = positionErrors(selfPairs(gt, est));
  EXPECT_EQ(e.count, 4u);
  EXPECT_NEAR(e.ate_rmse_m, std::sqrt((9.0 + 16.0 + 144.0) / 4.0), kExact);
  EXPECT_NEAR(e.rmse_xyz_m.x(), 1.5, kExact);   // sqrt(9/4)
  EXPECT_NEAR(e.rmse_xyz_m.y(), 2.0, kExact);   // sqrt(16/4)
  EXPECT_NEAR(e.rmse_xyz_m.z(), 6.0, kExact);   // sqrt(144/4)
  EXPECT_NEAR(e.mean_m, 19.0 / 4.0, kExact);
  EXPECT_NEAR(e.median_m, 3.5, kExact);  // even count: mean of 3 and 4
  EXPECT_NEAR(e.max_m, 12.0, kExact);
}

TEST(Metrics, HorizontalAndVerticalCdfPointsByHand) {
  // Ten poses: horizontal errors (3k, 4k) -> 5k m and vertical errors -k/10 m, k = 1..10, in shuffled order. The
  // nearest-rank points of ten values are the 5th, 8th and 9th smallest.
  const Trajectory gt = line(0.0, 0.0, 10.0, 0.9);
  ASSERT_EQ(gt.size(), 10u);
  Trajectory est = gt;
  const int order[10] = {7, 2, 9, 1, 10, 4, 6, 3, 8, 5};
  for (int i = 0; i < 10; ++i) {
    const double k = order[i];
    est[i].p_body_in_world += Vec3(3 * k, 4 * k, -0.1 * k);
  }
  const PositionErrors e = positionErrors(selfPairs(gt, est));
  EXPECT_NEAR(e.horizontal_m.p50, 25.0, kExact);
  EXPECT_NEAR(e.horizontal_m.p80, 40.0, kExact);
  EXPECT_NEAR(e.horizontal_m.p90, 45.0, kExact);
  EXPECT_NEAR(e.vertical_m.p50, 0.5, kExact);
  EXPECT_NEAR(e.vertical_m.p80, 0.8, kExact);
  EXPECT_NEAR(e.vertical_m.p90, 0.9, kExact);
  const Json j = evaluationRecord(evaluateTrajectory(est, gt));
  EXPECT_NEAR(j.at("horizontal_error_m").at("p80").get<double>(), 40.0, kExact);
  EXPECT_NEAR(j.at("vertical_error_m").at("p90").get<double>(), 0.9, kExact);
}

TEST(Metrics, KnownRotationsSplitIntoTiltAndYaw) {
  const Trajectory gt = line(0.5, 0.2, 20.0, 5.0);  // level, yawing: tilt and yaw separate cleanly
  // World yaw error of 5 deg: angle 5, yaw 5, tilt 0.
  Trajectory est = gt;
  for (auto& p : est) p.q_world_body = yawQuat(5 * kDeg) * p.q_world_body;
  RotationErrors r = rotationErrors(selfPairs(gt, est));
  EXPECT_NEAR(r.rmse_deg, 5.0, 1e-9);  // 1e-9 deg: Log of a rotation matrix near 5 deg, double precision
  EXPECT_NEAR(r.rmse_yaw_deg, 5.0, 1e-9);
  EXPECT_NEAR(r.rmse_roll_pitch_deg, 0.0, 1e-9);
  EXPECT_NEAR(r.max_deg, 5.0, 1e-9);
  // Body roll error of 3 deg: angle 3, tilt 3, yaw 0.
  est = gt;
  for (auto& p : est) p.q_world_body = p.q_world_body * Quat(Eigen::AngleAxisd(3 * kDeg, Vec3::UnitX()));
  r = rotationErrors(selfPairs(gt, est));
  EXPECT_NEAR(r.rmse_deg, 3.0, 1e-9);
  EXPECT_NEAR(r.rmse_roll_pitch_deg, 3.0, 1e-9);
  EXPECT_NEAR(r.rmse_yaw_deg, 0.0, 1e-9);
  // Half the poses 3 deg off, half 4 deg: RMSE sqrt((9 + 16) / 2).
  est = gt;
  for (size_t k = 0; k < est.size(); ++k)
    est[k].q_world_body = est[k].q_world_body * Quat(Eigen::AngleAxisd((k % 2 ? 4 : 3) * kDeg, Vec3::UnitY()));
  r = rotationErrors(selfPairs(gt, est));
  // gt has an odd count (101): 51 poses at 3 deg, 50 at 4 deg.
  EXPECT_NEAR(r.rmse_deg, std::sqrt((51 * 9.0 + 50 * 16.0) / 101.0), 1e-9);
  EXPECT_NEAR(r.max_deg, 4.0, 1e-9);
  // Yaw error wraps: 350 deg off is -10 deg.
  est = gt;
  for (auto& p : est) p.q_world_body = yawQuat(350 * kDeg) * p.q_world_body;
  EXPECT_NEAR(rotationErrors(selfPairs(gt, est)).rmse_yaw_deg, 10.0, 1e-9);
}

// The split must not depend on how the body axes are mounted: EuRoC's IMU has x up (body z horizontal), where a
// ZYX-yaw or body-z-axis split mixes heading and tilt. Same errors on an x-up body give the same numbers.
TEST(Metrics, TiltAndYawSplitIsIndependentOfTheBodyAxes) {
  Trajectory gt = line(0.5, 0.2, 20.0, 5.0);
  const Quat x_up(Eigen::AngleAxisd(-M_PI / 2, Vec3::UnitY()));  // body x along world z
  for (auto& p : gt) p.q_world_body = p.q_world_body * x_up;
  ASSERT_NEAR((gt[7].q_world_body.toRotationMatrix().col(0) - Vec3::UnitZ()).norm(), 0.0, 1e-12);
  // World heading error of 5 deg.
  Trajectory est = gt;
  for (auto& p : est) p.q_world_body = yawQuat(5 * kDeg) * p.q_world_body;
  RotationErrors r = rotationErrors(selfPairs(gt, est));
  EXPECT_NEAR(r.rmse_yaw_deg, 5.0, 1e-9);
  EXPECT_NEAR(r.rmse_roll_pitch_deg, 0.0, 1e-9);
  // A 3 deg tilt about a world-horizontal axis (world x): tilt 3, heading 0.
  est = gt;
  for (auto& p : est) p.q_world_body = Quat(Eigen::AngleAxisd(3 * kDeg, Vec3::UnitX())) * p.q_world_body;
  r = rotationErrors(selfPairs(gt, est));
  EXPECT_NEAR(r.rmse_deg, 3.0, 1e-9);
  EXPECT_NEAR(r.rmse_roll_pitch_deg, 3.0, 1e-9);
  EXPECT_NEAR(r.rmse_yaw_deg, 0.0, 1e-9);
  // A rotation about the body x axis (vertical here) is a pure heading error.
  est = gt;
  for (auto& p : est) p.q_world_body = p.q_world_body * Quat(Eigen::AngleAxisd(4 * kDeg, Vec3::UnitX()));
  r = rotationErrors(selfPairs(gt, est));
  EXPECT_NEAR(r.rmse_yaw_deg, 4.0, 1e-9);
  EXPECT_NEAR(r.rmse_roll_pitch_deg, 0.0, 1e-9);
}

TEST(Metrics, TimeShiftWithInterpolation) {
  // Ground truth: 1 m/s along x, 0.2 rad/s yaw, at 200 Hz. Linear motion and constant-rate rotation are exactly
  // what lerp and slerp reproduce, so interpolation is exact.
  const Trajectory gt = line(1.0, 0.2, 200.0, 10.0);
  // Estimate: exact poses at 10 Hz stamps 1.3 ms after a ground-truth stamp.
  const double off = 0.0013;
  Trajectory est = line(1.0, 0.2, 10.0, 9.0, 100.0 + off);
  for (auto& p : est) {
    const double s = p.t_s - 100.0;
    p.p_body_in_world = Vec3(s, 0.5, 1.0);
    p.q_world_body = yawQuat(0.2 * s);
  }
  const auto ip = associate(est, gt, {Association::kInterpolate, 0.02});
  ASSERT_EQ(ip.size(), est.size());
  // 1e-9 m: stamps near 100 s carry 1.4e-14 s rounding; lerp weights and slerp at double precision.
  EXPECT_LT(positionErrors(ip).ate_rmse_m, 1e-9);
  EXPECT_LT(rotationErrors(ip).rmse_deg, 1e-7);  // 1e-7 deg ~ 2e-9 rad: slerp's acos/sin near 1 mrad
  // Nearest association pairs with the stamp 1.3 ms earlier: error = 1.3 mm, yaw 0.2 * 1.3 ms.
  const auto np = associate(est, gt, {Association::kNearest, 0.02});
  EXPECT_NEAR(positionErrors(np).ate_rmse_m, off, 1e-9);
  EXPECT_NEAR(rotationErrors(np).rmse_yaw_deg, 0.2 * off / kDeg, 1e-7);
  // A lagging position (x(t - 0.05) reported at t) under interpolation gives exactly |v| * 0.05.
  Trajectory lag = est;
  for (auto& p : lag) p.p_body_in_world.x() -= 0.05;
  EXPECT_NEAR(positionErrors(associate(lag, gt, {Association::kInterpolate, 0.02})).ate_rmse_m, 0.05, 1e-9);
}

TEST(Metrics, AlignmentRemovesARigidTransformExactly) {
  const Trajectory gt = flight3d();
  const Mat3 R = so3::Exp(Vec3(0.3, -0.2, 1.1));
  const Vec3 t(5.0, -2.0, 0.7);
  Trajectory est = gt;
  for (auto& p : est) {
    p.p_body_in_world = R * p.p_body_in_world + t;
    p.q_world_body = Quat(R) * p.q_world_body;
  }
  const auto pairs = selfPairs(gt, est);
  EXPECT_GT(positionErrors(pairs).ate_rmse_m, 1.0);
  const RigidTransform T = umeyamaAlignment(pairs);
  // 1e-9: a 3x3 SVD of a well-spread point cloud recovers R and t to ~1e-13; 1e-9 leaves room for larger rooms.
  EXPECT_LT((T.R_gt_est - R.transpose()).norm(), 1e-9);
  EXPECT_LT((T.t_gt_est + R.transpose() * t).norm(), 1e-9);
  const auto aligned = alignSE3(pairs);
  EXPECT_LT(positionErrors(aligned).ate_rmse_m, 1e-9);
  EXPECT_LT(rotationErrors(aligned).rmse_deg, 1e-7);  // 1e-7 deg ~ 2e-9 rad, from the 1e-9 bound on R
  // RPE is invariant to a rigid transform of the whole estimate (before or after alignment).
  EXPECT_LT(relativeErrorsByCount(pairs, 1).rmse_trans_m, 1e-9);
  EXPECT_LT(relativeErrorsByCount(pairs, 1).rmse_rot_deg, 1e-7);
}

TEST(Metrics, AlignmentNeverReflects) {
  // Mirror-image estimate (x -> -x): the best proper rotation is not the reflection (Umeyama's S = diag(1,1,-1)).
  const Trajectory gt = flight3d();
  Trajectory est = gt;
  for (auto& p : est) p.p_body_in_world.x() *= -1.0;
  const RigidTransform T = umeyamaAlignment(selfPairs(gt, est));
  EXPECT_NEAR(T.R_gt_est.determinant(), 1.0, 1e-12);  // a rotation up to rounding
}

TEST(Metrics, RelativeErrorsByHand) {
  // gt: 1 m/s along x at 10 Hz for 5 s. est: 1.1 m/s. Every 0.1 s step is 1 cm too long; every 1 s step 10 cm.
  const Trajectory gt = line(1.0, 0.0, 10.0, 5.0);
  const Trajectory est = line(1.1, 0.0, 10.0, 5.0);
  const auto pairs = selfPairs(gt, est);
  const RelativeErrors c = relativeErrorsByCount(pairs, 1);
  EXPECT_EQ(c.count, 50u);
  EXPECT_NEAR(c.rmse_trans_m, 0.01, 1e-12);  // 1e-12 m: differences of O(5 m) numbers
  EXPECT_NEAR(c.rmse_rot_deg, 0.0, 1e-12);
  const RelativeErrors d = relativeErrorsByTime(pairs, 1.0);
  EXPECT_EQ(d.count, 41u);  // start poses 0.0 .. 4.0 s
  EXPECT_NEAR(d.rmse_trans_m, 0.1, 1e-12);
  EXPECT_EQ(relativeErrorsByCount(pairs, 10).count, 41u);
  EXPECT_NEAR(relativeErrorsByCount(pairs, 10).rmse_trans_m, 0.1, 1e-12);
  // Hovering gt, est yawing at 10 deg/s: 1 deg per 0.1 s step, 10 deg per 1 s.
  const Trajectory hover = line(0.0, 0.0, 10.0, 5.0);
  const Trajectory spin = line(0.0, 10.0 * kDeg, 10.0, 5.0);
  const auto sp = selfPairs(hover, spin);
  EXPECT_NEAR(relativeErrorsByCount(sp, 1).rmse_rot_deg, 1.0, 1e-9);  // 1e-9 deg: Log near 1 deg
  EXPECT_NEAR(relativeErrorsByTime(sp, 1.0).rmse_rot_deg, 10.0, 1e-9);
  // Shorter than the delta: no pair, NaN.
  const RelativeErrors none = relativeErrorsByTime(sp, 60.0);
  EXPECT_EQ(none.count, 0u);
  EXPECT_TRUE(std::isnan(none.rmse_trans_m));
}

TEST(Metrics, RelativeErrorIsEvoDefinition) {
  // One hand-made step from the identity: gt moves to (1, 0, 0) without turning (Q_rel = (I, (1,0,0))); est moves to
  // (0, 1, 0) and yaws 90 deg (P_rel = (Rz90, (0,1,0))). Sturm/evo: E = Q_rel^-1 P_rel = (Rz90, (-1, 1, 0)), so
  // trans = sqrt(2) and rot = 90 deg. (A "difference of translation norms" definition would give 0 here.)
  Trajectory gt(2), est(2);
  gt[0].t_s = est[0].t_s = 1.0;
  gt[1].t_s = est[1].t_s = 2.0;
  gt[1].p_body_in_world = Vec3(1, 0, 0);
  est[1].p_body_in_world = Vec3(0, 1, 0);
  est[1].q_world_body = yawQuat(M_PI / 2);
  const RelativeErrors r = relativeErrorsByCount(selfPairs(gt, est), 1);
  EXPECT_NEAR(r.rmse_trans_m, std::sqrt(2.0), kExact);
  EXPECT_NEAR(r.rmse_rot_deg, 90.0, 1e-9);  // 1e-9 deg: Log at 90 deg
}

TEST(Metrics, AssociationDropsFarPairsAndPicksNearest) {
  const Trajectory gt = line(1.0, 0.0, 10.0, 1.0);  // stamps 100.0, 100.1, ... 101.0
  Trajectory est;
  for (double t : {99.5, 100.04, 100.06, 100.5 + 0.03, 102.0}) {
    StampedPose p;
    p.t_s = t;
    est.push_back(p);
  }
  // Each estimate is 30-40 ms from its nearest gt stamp (or outside the gt span): nothing within 20 ms.
  expectInvalid([&] { associate(est, gt, {Association::kNearest, 0.02}); }, {"do not overlap", "max_dt"});
  const auto pairs = associate(est, gt, {Association::kNearest, 0.045});
  ASSERT_EQ(pairs.size(), 3u);  // 99.5 and 102.0 are 0.5 s and 1 s away
  EXPECT_DOUBLE_EQ(pairs[0].gt.t_s, 100.0);
  EXPECT_NEAR(pairs[1].gt.t_s, 100.1, 1e-12);  // 100 + 1 / 10 in double
  EXPECT_NEAR(pairs[2].gt.t_s, 100.5, 1e-12);
}

TEST(Metrics, AssociationNearestChoosesTheCloserNeighbour) {
  const Trajectory gt = line(1.0, 0.0, 10.0, 1.0);
  Trajectory est(3);
  est[0].t_s = 100.01;   // -> 100.0
  est[1].t_s = 100.19;   // -> 100.2
  est[2].t_s = 100.35;   // 50 ms from both: dropped at max_dt 0.02
  const auto pairs = associate(est, gt, {Association::kNearest, 0.02});
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_DOUBLE_EQ(pairs[0].gt.t_s, 100.0);
  EXPECT_NEAR(pairs[1].gt.t_s, 100.2, 1e-12);  // 100 + 2 / 10 in double
  EXPECT_DOUBLE_EQ(pairs[1].t_s, 100.19);
  // Interpolation never extrapolates past the ends.
  Trajectory outside(1);
  outside[0].t_s = 101.01;
  expectInvalid([&] { associate(outside, gt, {Association::kInterpolate, 0.02}); }, {"do not overlap"});
}

TEST(Metrics, InputValidationNamesTheInput) {
  const Trajectory gt = line(1.0, 0.0, 10.0, 1.0);
  Trajectory unsorted = gt;
  std::swap(unsorted[3], unsorted[4]);
  expectInvalid([&] { associate(unsorted, gt); }, {"estimate", "not sorted", "pose 4"});
  expectInvalid([&] { associate(gt, unsorted); }, {"ground truth", "not sorted"});
  Trajectory dup = gt;
  dup[5].t_s = dup[4].t_s;
  expectInvalid([&] { associate(gt, dup); }, {"ground truth", "duplicated"});
  expectInvalid([&] { associate(dup, gt); }, {"estimate", "duplicated"});
  expectInvalid([&] { associate({}, gt); }, {"estimate", "empty"});
  const Trajectory later = line(1.0, 0.0, 10.0, 1.0, 500.0);
  expectInvalid([&] { associate(later, gt); }, {"do not overlap"});
  expectInvalid([&] { positionErrors({}); }, {"no pose pairs"});
  expectInvalid([&] { umeyamaAlignment({}); }, {"at least 3"});
  expectInvalid([&] { relativeErrorsByCount(selfPairs(gt, gt), 0); }, {"delta_pairs"});
}

TEST(Metrics, ReportJsonHasTheDocumentedKeys) {
  const Trajectory gt = flight3d();
  Trajectory est = gt;
  for (auto& p : est) p.p_body_in_world += Vec3(0.0, 0.0, 0.25);
  EvaluationOptions o;
  const EvaluationReport r = evaluateTrajectory(est, gt, o);
  EXPECT_NEAR(r.position.ate_rmse_m, 0.25, kExact);
  const std::string j = toJson(r);
  for (const char* k : {"\"ate_m\"", "\"rmse_xyz_m\"", "\"mean_m\"", "\"median_m\"", "\"max_m\"", "\"rot_rmse_deg\"",
                        "\"rot_rmse_roll_pitch_deg\"", "\"rot_rmse_yaw_deg\"", "\"rpe_consecutive\"", "\"rpe_1s\"",
                        "\"trans_m\"", "\"rot_deg\"", "\"count\"", "\"aligned\": false"})
    EXPECT_NE(j.find(k), std::string::npos) << k << "\n" << j;
  o.align = true;
  const EvaluationReport a = evaluateTrajectory(est, gt, o);
  EXPECT_LT(a.position.ate_rmse_m, 1e-9);  // 1e-9 m: see AlignmentRemovesARigidTransformExactly
  EXPECT_NE(toJson(a).find("\"aligned\": true"), std::string::npos);
}
