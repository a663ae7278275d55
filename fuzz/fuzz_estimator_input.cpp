// libFuzzer harness: the estimators' input path fed with arbitrary interleavings of IMU samples and ranges (stamps
// out of order, repeated, jumping far ahead, NaN / Inf values, unknown base stations, negative ranges and sigmas).
// Every estimator must reject or absorb what it is given: no crash, no sanitizer report, no hang, and a final
// trajectory without NaN.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <stdexcept>

#include "fuzz_util.h"
#include "toa_imu_localization/baseline/eskf.h"
#include "toa_imu_localization/baseline/particle_filter.h"
#include "toa_imu_localization/pipeline/stream_estimators.h"

using namespace til;

namespace {

std::vector<BaseStation> stations() {
  // A layout of its own (four corners at different heights), not the paper's.
  return {{1, Vec3(-5, -5, 1)}, {2, Vec3(5, -5, 3)}, {3, Vec3(5, 5, 1.5)}, {4, Vec3(-5, 5, 4)}};
}

std::unique_ptr<pipeline::StreamEstimator> make(uint8_t which) {
  switch (which % 3) {
    case 0: {
      pipeline::EstimatorParams p;
      p.base_stations = stations();
      return std::make_unique<pipeline::GraphStreamEstimator>(p, 2);
    }
    case 1: {
      baseline::EskfParams p;
      p.input.base_stations = stations();
      return std::make_unique<baseline::Eskf>(p);
    }
    default: {
      baseline::PfParams p;
      p.input.base_stations = stations();
      p.particles = 30;
      return std::make_unique<baseline::ParticleFilter>(p);
    }
  }
}

void checkFinite(const std::vector<pipeline::NavState>& traj) {
  for (const auto& s : traj)
    if (!s.pose.p_body_in_world.allFinite() || !s.pose.R_world_body.allFinite()) {
      std::fprintf(stderr, "non-finite state at t=%g\n", s.t_s);
      std::abort();
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Bytes in(data, size);
  auto est = make(in.u8());
  pipeline::NavState x0;
  x0.v_world = Vec3(in.number(2.0), in.number(2.0), in.number(1.0));
  if (!x0.v_world.allFinite()) x0.v_world.setZero();  // the initial state comes from checked ground truth
  double t = 0.0;
  bool initialised = false;
  // At most 600 events: enough for several nodes and ranges, short enough for many runs per second.
  for (int e = 0; e < 600 && !in.empty(); ++e) {
    const uint8_t op = in.u8();
    // Mostly a normal IMU period, sometimes a gap, a step back, a repeated stamp or an arbitrary number.
    const uint8_t step = in.u8();
    if (step < 200) t += 0.005;
    else if (step < 220) t += 0.005 * (step - 199);
    else if (step < 235) t -= 0.01 * (step - 219);
    else if (step < 245) {
    } else t = in.number(1e3);
    try {
      if (!initialised && op % 8 == 7) {
        x0.t_s = std::isfinite(t) ? t : 0.0;
        est->initialize(x0);
        initialised = true;
      } else if (op % 4 == 0) {
        RangeMeasurement r;
        r.t_s = t;
        r.bs_id = int(in.u8() % 6);  // 0 and 5 are unknown
        r.range_m = 7.0 + in.number(10.0);
        r.sigma_m = in.number(1.0);
        est->addRange(r);
      } else {
        ImuSample s;
        s.t_s = t;
        s.gyro_radps = Vec3(in.number(3.0), in.number(3.0), in.number(3.0));
        s.acc_mps2 = Vec3(in.number(20.0), in.number(20.0), 9.81 + in.number(20.0));
        est->addImu(s);
      }
    } catch (const std::exception& ex) {
      // The input path's contract: bad samples and ranges are rejected and counted, never thrown.
      std::fprintf(stderr, "exception from the input path: %s\n", ex.what());
      std::abort();
    }
  }
  try {
    est->finish();
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "exception from finish(): %s\n", ex.what());
    std::abort();
  }
  checkFinite(est->trajectory());
  return 0;
}
