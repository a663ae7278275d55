// libFuzzer harness: the one input path (pipeline::InputSequencer) and the estimators behind it (graph, ESKF, PF)
// fed with arbitrary interleavings of IMU samples, TOA epochs and ground-truth poses: stamps out of order,
// repeated, jumping far ahead or back, NaN / Inf and huge values, unknown base stations, negative ranges and
// sigmas. The input path's contract: bad input is rejected and counted, a failing estimator is recovered; nothing
// is thrown, nothing crashes, no sanitizer report, no hang, and the final trajectory has no NaN.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <stdexcept>

#include "fuzz_util.h"
#include "toa_imu_localization/input/input_sequencer.h"
#include "toa_imu_localization/estimation/stream_estimators.h"

using namespace til;

namespace {

pipeline::EstimatorSpec options() {
  pipeline::EstimatorSpec opt;
  // A layout of its own (four corners at different heights), not the default deployment.
  const Vec3 p[4] = {Vec3(-5, -5, 1), Vec3(5, -5, 3), Vec3(5, 5, 1.5), Vec3(-5, 5, 4)};
  for (int i = 0; i < 4; ++i) {
    StationConfig s;
    s.bs = {i + 1, p[i]};
    s.prs_id = i + 1;
    s.comb_offset = i;
    opt.stations.push_back(s);
  }
  opt.refine_iterations = 2;
  return opt;
}

void checkFinite(const std::vector<NavState>& traj) {
  for (const auto& s : traj)
    if (!s.pose.p_body_in_world.allFinite() || !s.pose.R_world_body.allFinite()) {
      std::fprintf(stderr, "non-finite state at t=%g\n", s.t_s);
      std::abort();
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Bytes in(data, size);
  static const pipeline::EstimatorSpec opt = options();
  const char* names[3] = {"graph", "eskf", "pf"};
  const std::string name = names[in.u8() % 3];
  const std::map<std::string, std::string> settings =
      name == "pf" ? std::map<std::string, std::string>{{"particles", "30"}} : std::map<std::string, std::string>{};
  pipeline::SequencerParams sp;
  const bool with_gt = in.u8() % 2 == 0;
  if (!with_gt) sp.init.mode = "config";
  try {
    pipeline::InputSequencer seq(sp, [&] { return std::shared_ptr<StreamEstimator>(pipeline::makeStreamEstimator(name, opt, settings)); });
    double t = 0.0;
    // At most 600 events: enough for several epochs and ranges, short enough for many runs per second.
    for (int e = 0; e < 600 && !in.empty(); ++e) {
      const uint8_t op = in.u8();
      // Mostly a normal IMU period, sometimes a gap, a step back, a repeated stamp or an arbitrary number.
      const uint8_t step = in.u8();
      if (step < 200) t += 0.005;
      else if (step < 220) t += 0.005 * (step - 199);
      else if (step < 235) t -= 0.01 * (step - 219);
      else if (step < 245) {
      } else t = in.number(1e3);
      switch (op % 8) {
        case 0:
        case 1: {
          std::vector<RangeMeasurement> rs;
          const int n = in.u8() % 6;
          for (int k = 0; k < n; ++k) {
            RangeMeasurement r;
            r.t_s = t;
            r.bs_id = int(in.u8() % 6);  // 0 and 5 are unknown
            r.range_m = 7.0 + in.number(10.0);
            r.sigma_m = in.number(1.0);
            rs.push_back(r);
          }
          seq.addRanges(t, rs);
          break;
        }
        case 2: {
          StampedPose p;
          p.t_s = t;
          p.p_body_in_world = Vec3(in.number(5.0), in.number(5.0), 1.0 + in.number(2.0));
          p.q_world_body = Quat(1.0 + in.number(1.0), in.number(1.0), in.number(1.0), in.number(1.0));
          seq.addGroundTruth(p);
          break;
        }
        default: {
          ImuSample s;
          s.t_s = t;
          s.gyro_radps = Vec3(in.number(3.0), in.number(3.0), in.number(3.0));
          s.acc_mps2 = Vec3(in.number(20.0), in.number(20.0), 9.81 + in.number(20.0));
          seq.addImu(s);
        }
      }
    }
    seq.finish();
    checkFinite(seq.trajectory());
  } catch (const std::exception& ex) {
    // The input path's contract: bad samples and ranges are rejected and counted, never thrown.
    std::fprintf(stderr, "exception from the input path: %s\n", ex.what());
    std::abort();
  }
  return 0;
}
