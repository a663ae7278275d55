/// @file input_events.h
/// @brief Shared by the input-path harnesses (fuzz_estimator_input, fuzz_estimators): the input bytes turned into
///        an interleaving of IMU samples, TOA epochs, ground-truth poses and (optionally) heights and operations fed
///        to a pipeline::InputSequencer: stamps out of order, repeated, jumping far ahead or back, NaN / Inf and
///        huge values, unknown base stations, other measurement types, negative ranges and sigmas.
#pragma once

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <stdexcept>
#include <vector>

#include "fuzz_util.h"
#include "toa_imu_localization/input/input_sequencer.h"

namespace til {
namespace fuzz {

/// A violated invariant: the harness' own finding (libFuzzer saves the input).
inline void require(bool ok, const char* what) {
  if (ok) return;
  std::fprintf(stderr, "invariant violated: %s\n", what);
  std::abort();
}

struct FeedOptions {
  int max_events = 600;
  /// The usual step between two events [s] (the IMU period; gaps and steps back are multiples of it or drawn).
  double step_s = 0.005;
  /// Also downward ranges, setPose, restart and the TOA stream's liveness.
  bool operations = false;
  /// False: no ground-truth stream (its events become IMU samples).
  bool ground_truth = true;
  /// Stations that a range may be consistent with (true distance from `truth` plus a little noise).
  std::vector<BaseStation> stations;
  Vec3 truth = Vec3(0.5, -0.5, 1.2);
  /// Checked after each event: true stops the feed (e.g. enough epochs for an expensive estimator).
  std::function<bool()> stop;
  /// The feed stops once the usual steps and gaps have moved the stamps this far ahead [s]: it bounds the epochs
  /// of one input (the IMU hold hands them over at once, so stop() cannot). Arbitrary stamps are not counted.
  double max_advance_s = std::numeric_limits<double>::infinity();
};

/// Feeds events from in until it is empty, max_events or stop(). Unknown station ids: 0 and stations.size() + 1.
inline void feed(Bytes& in, pipeline::InputSequencer& seq, const FeedOptions& o) {
  const int ids = int(o.stations.size()) + 2;
  double t = 0.0, advance = 0.0;
  ImuSample imu;
  imu.acc_mps2 = Vec3(0.0, 0.0, 9.81);
  for (int e = 0; e < o.max_events && !in.empty() && !(o.stop && o.stop()) && advance <= o.max_advance_s; ++e) {
    const uint8_t op = in.u8();
    // Mostly the usual step, sometimes a gap, a step back, a repeated stamp or an arbitrary number.
    const uint8_t step = in.u8();
    if (step < 200) t += o.step_s, advance += o.step_s;
    else if (step < 220) t += o.step_s * (step - 199), advance += o.step_s * (step - 199);
    else if (step < 235) t -= 0.01 * (step - 219);
    else if (step < 245) {
    } else t = in.number(1e3);
    int kind = op % 16;
    if ((!o.operations && (kind == 4 || kind == 5)) || (!o.ground_truth && kind == 3)) kind = 15;
    switch (kind) {
      case 0:
      case 1:
      case 2: {
        std::vector<RangeMeasurement> rs;
        const int n = in.u8() % 6;
        for (int k = 0; k < n; ++k) {
          RangeMeasurement r;
          r.t_s = t;
          r.bs_id = int(in.u8() % ids);
          const uint8_t f = in.u8();
          // Mostly TOA; a few of every type (most estimators reject some of them) and a few not detected.
          if (f >= 224) r.type = MeasurementType(f % 4);
          if (r.type == MeasurementType::kTdoa) r.ref_bs_id = int(in.u8() % ids);
          r.detected = f != 255;
          if (f & 0x40) r.t_s += 0.001 * (f % 7);  // off the epoch grid, within the tolerance or not
          const BaseStation* bs = nullptr;
          for (const auto& b : o.stations)
            if (b.id == r.bs_id) bs = &b;
          // Consistent with one position (so that a range fix and a self-initialisation can succeed), or any.
          r.range_m = (f & 0x20) && bs ? (o.truth - bs->p_in_world).norm() + in.number(0.3) : 7.0 + in.number(10.0);
          r.sigma_m = in.number(1.0);
          rs.push_back(r);
        }
        seq.addRanges(t, rs);
        break;
      }
      case 3: {
        StampedPose p;
        p.t_s = t;
        p.p_body_in_world = Vec3(in.number(5.0), in.number(5.0), 1.0 + in.number(2.0));
        p.q_world_body = Quat(1.0 + in.number(1.0), in.number(1.0), in.number(1.0), in.number(1.0));
        seq.addGroundTruth(p);
        break;
      }
      case 4: {
        HeightMeasurement h;
        h.t_s = t + 0.001 * (in.u8() % 4);
        h.range_m = 1.2 + in.number(2.0);
        h.sigma_m = in.number(0.1);
        seq.addHeight(h);
        break;
      }
      case 5: {
        const uint8_t which = in.u8();
        if (which % 8 == 0) {
          // The documented refusals: a non-finite pose, or an estimator that has given up.
          Pose3 pose;
          pose.p_body_in_world = Vec3(in.number(5.0), in.number(5.0), in.number(5.0));
          const Quat q(1.0 + in.number(1.0), in.number(1.0), in.number(1.0), in.number(1.0));
          if (q.coeffs().allFinite() && q.norm() > 1e-3) pose.R_world_body = q.normalized().toRotationMatrix();
          const bool refuse = !pose.p_body_in_world.allFinite() || seq.failed();
          bool refused = false;
          try {
            seq.setPose(pose, "fuzz");
          } catch (const std::invalid_argument&) {
            refused = true;
          }
          require(refused == refuse, "setPose refused a valid pose or took an invalid one");
        } else if (which % 8 == 1) {
          const bool refuse = seq.failed();
          bool refused = false;
          try {
            seq.restart("fuzz");
          } catch (const std::invalid_argument&) {
            refused = true;
          }
          require(refused == refuse, "restart refused while running or taken after giving up");
        } else if (which % 8 == 2) {
          // The ROS worker's wall-clock verdict on the TOA stream: live (its epochs still arrive) or silent.
          seq.setToaStreamLive(in.u8() & 1);
        } else {
          (void)seq.propagated();
        }
        break;
      }
      case 6:
      case 7:
      case 8:
        // An IMU sample with the previous one's values: two bytes a sample, so that an input of a few KB is
        // seconds of a 200 Hz IMU.
        imu.t_s = t;
        seq.addImu(imu);
        break;
      default:
        imu.t_s = t;
        imu.gyro_radps = Vec3(in.number(3.0), in.number(3.0), in.number(3.0));
        imu.acc_mps2 = Vec3(in.number(20.0), in.number(20.0), 9.81 + in.number(20.0));
        seq.addImu(imu);
    }
  }
}

}  // namespace fuzz
}  // namespace til
