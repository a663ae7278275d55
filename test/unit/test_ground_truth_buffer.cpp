// Streaming ground-truth helpers: the Vicon marker round trip, receiver states equal to radio::sampleTrajectory,
// the initial state, and the static IMU alignment.
#include <gtest/gtest.h>

#include "toa_imu_localization/sim/synthetic.h"
#include "toa_imu_localization/input/ground_truth_buffer.h"
#include "toa_imu_localization/estimation/static_alignment.h"
#include "toa_imu_localization/radio/toa_generator.h"

using namespace til;
using namespace til::pipeline;

namespace {
const std::vector<double> kTBS = {0.33638, -0.01749, 0.94156, 0.06901, -0.02078, -0.99972, -0.01114, -0.02781,
                                  0.94150, -0.01582, -0.33665, -0.12395, 0.0, 0.0, 0.0, 1.0};
}

TEST(GroundTruthBuffer, MarkerRoundTripIsExact) {
  const auto T = poseFromRowMajor4x4(kTBS);
  ASSERT_TRUE(T);
  EXPECT_NEAR((T->R_world_body.transpose() * T->R_world_body - Mat3::Identity()).norm(), 0.0, 1e-14);
  const auto flight = synthetic::generateFlight(synthetic::FlightOptions::noiseFree());
  for (size_t i = 0; i < flight.dataset.groundtruth.size(); i += 997) {
    const auto& b = flight.dataset.groundtruth[i];
    const auto m = markerFromBody(b, *T);
    // The marker is where T_BS says: p_marker_in_world = p_body + R_body * t_BS.
    EXPECT_NEAR((m.p_body_in_world - (b.p_body_in_world + b.q_world_body * T->p_body_in_world)).norm(), 0.0, 1e-12);
    const auto back = bodyFromMarker(m, *T);
    EXPECT_NEAR((back.p_body_in_world - b.p_body_in_world).norm(), 0.0, 1e-12);
    EXPECT_NEAR(back.q_world_body.angularDistance(b.q_world_body), 0.0, 1e-7);
  }
  EXPECT_FALSE(poseFromRowMajor4x4({1, 2, 3}));
  std::vector<double> bad = kTBS;
  bad[15] = 2.0;
  EXPECT_FALSE(poseFromRowMajor4x4(bad));
}

TEST(GroundTruthBuffer, ReceiverStatesEqualSampleTrajectory) {
  synthetic::FlightOptions fo;
  fo.duration_s = 5.0;
  const auto gt = synthetic::generateFlight(fo).dataset.groundtruth;
  const double rate = 1.0 / ((gt.front().t_s + 0.2) - gt.front().t_s);
  const auto track = radio::sampleTrajectory(gt, rate);
  GroundTruthBuffer buf;
  size_t k = 0, checked = 0;
  for (const auto& p : gt) {
    ASSERT_TRUE(buf.add(p));
    while (k < track.size() && buf.back().t_s > track[k].t_s) {
      const auto s = buf.receiverAt(track[k].t_s);
      ASSERT_TRUE(s);
      EXPECT_EQ(s->p_rx_in_world, track[k].p_rx_in_world) << "epoch " << k;
      EXPECT_EQ(s->v_rx_in_world, track[k].v_rx_in_world) << "epoch " << k;
      ++k, ++checked;
    }
    buf.pruneBefore(p.t_s - 1.0);
  }
  EXPECT_GE(checked, track.size() - 1);
  EXPECT_FALSE(buf.add(gt.back()));  // not after the newest
  StampedPose nan = gt.back();
  nan.t_s += 1;
  nan.p_body_in_world.x() = std::nan("");
  EXPECT_FALSE(buf.add(nan));
}

TEST(GroundTruthBuffer, InitialStateVelocityFromDifferencing) {
  const auto flight = synthetic::generateFlight(synthetic::FlightOptions::noiseFree());
  GroundTruthBuffer buf;
  const double t0 = flight.dataset.groundtruth[100].t_s;
  for (size_t i = 0; i < 100 + 30; ++i) buf.add(flight.dataset.groundtruth[i]);
  EXPECT_FALSE(buf.initialStateAt(t0));  // needs t0 + 0.2 s
  for (size_t i = 130; i < 200; ++i) buf.add(flight.dataset.groundtruth[i]);
  const auto x0 = buf.initialStateAt(t0);
  ASSERT_TRUE(x0);
  EXPECT_NEAR((x0->pose.p_body_in_world - flight.dataset.groundtruth[100].p_body_in_world).norm(), 0.0, 1e-12);
  EXPECT_LT((x0->v_world - flight.v_world[100]).norm(), 0.01);
}

TEST(StaticAlignment, LevelsAndEstimatesGyroBias) {
  const Mat3 R = (Eigen::AngleAxisd(0.7, Vec3::UnitZ()) * Eigen::AngleAxisd(0.1, Vec3::UnitY()) *
                  Eigen::AngleAxisd(-0.05, Vec3::UnitX())).toRotationMatrix();
  const Vec3 bg(0.01, -0.02, 0.03);
  std::vector<ImuSample> w;
  for (int i = 0; i < 200; ++i) {
    ImuSample s;
    s.t_s = i * 0.005;
    s.acc_mps2 = R.transpose() * Vec3(0, 0, kGravity) + 1e-3 * Vec3(std::sin(i), std::cos(i), std::sin(2 * i));
    s.gyro_radps = bg + 1e-4 * Vec3(std::cos(i), std::sin(i), 0);
    w.push_back(s);
  }
  const auto a = alignStatic(w, 0.7);
  ASSERT_TRUE(a.ok) << a.problem;
  EXPECT_LT(Eigen::AngleAxisd(a.R_world_body.transpose() * R).angle(), 2e-3);
  EXPECT_LT((a.gyro_bias_radps - bg).norm(), 1e-4);
  for (auto& s : w) s.acc_mps2 *= 1.5;  // not gravity: moving
  EXPECT_FALSE(alignStatic(w).ok);
  EXPECT_FALSE(alignStatic({}).ok);
}
