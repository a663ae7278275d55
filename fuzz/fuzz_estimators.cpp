/// @file fuzz_estimators.cpp
/// @brief libFuzzer harness: the real estimators (graph, ESKF, PF, multilateration) behind the one input path
///        (pipeline::InputSequencer), fed arbitrary interleavings of IMU samples, TOA epochs and ground-truth
///        poses (input_events.h), with a few of their options drawn from the input (robust kernel, gate, range
///        bias and clock states, heights, the bounded smoother; a handful of particles). Each input runs a few
///        epochs only: under the sanitizers a graph node costs about a millisecond, and a short run reaches the
///        estimators' numerics (initialisation, first updates, recovery, final refinement) as well as a long one;
///        the input path itself is fuzzed at length in fuzz_estimator_input.cpp.
///        The contract: nothing is thrown, nothing crashes, no sanitizer report, no hang, and the final trajectory
///        has no NaN.
// -entropic=0: these harnesses reach 20-30 thousand coverage features, and libFuzzer's entropic schedule updates
// its rare-feature table for each of them on every run (a third of the time in a profile); without it the
// inputs run 1.2-1.6x faster and reach at least the same coverage in the same time (docs/results/robustness.md).
// libFuzzer options: -max_len=512 -entropic=0
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <stdexcept>

#include "fuzz_util.h"
#include "input_events.h"
#include "toa_imu_localization/estimation/stream_estimators.h"
#include "toa_imu_localization/input/input_sequencer.h"

using namespace til;
using fuzz::pick;

namespace {

std::vector<StationConfig> stations() {
  // A layout of its own (four corners at different heights), not the default deployment.
  const Vec3 p[4] = {Vec3(-5, -5, 1), Vec3(5, -5, 3), Vec3(5, 5, 1.5), Vec3(-5, 5, 4)};
  std::vector<StationConfig> out;
  for (int i = 0; i < 4; ++i) {
    StationConfig s;
    s.bs = {i + 1, p[i]};
    s.prs_id = i + 1;
    s.comb_offset = i;
    out.push_back(s);
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Bytes in(data, size);
  // Built once: the settings' tables and checks cost as much as a short run.
  static const std::vector<StationConfig> kStations = stations();
  static const pipeline::EstimatorSettings kBase = [] {
    pipeline::EstimatorSpec spec;
    spec.stations = kStations;
    return pipeline::settingsFor(spec);
  }();
  const char* names[4] = {"graph", "eskf", "pf", "multilateration"};
  const std::string name = pick(in, names);
  pipeline::EstimatorSettings s = kBase;
  const uint8_t a = in.u8(), b = in.u8();
  s.refine_iterations = a % 3;
  s.pf.particles = 2 + b % 15;
  if (name == "graph") {
    const char* kernels[] = {"huber", "none", "cauchy", "max_mixture"};
    s.graph.range_robust_kernel = kernels[(a >> 2) % 4];
    if (a & 0x10) s.graph.range_gate_sigmas = 0.0;
    else if (a & 0x40) s.graph.imu_noise_adaptation = true;  // it needs the gate
    const char* biases[] = {"none", "common", "constant", "random_walk", "gauss_markov"};
    s.graph.range_bias_model = biases[(b >> 4) % 5];
    if (b & 0x80) s.graph.clock_model = "two_state";
    if (a & 0x20) s.graph.max_height_range_m = 10.0;
    if (a & 0x80) {
      // The bounded mode: a window of two nodes, without history (or with it and the whole flight's refinement,
      // below).
      s.graph.smoother_window_s = 0.2;
      s.graph.keep_history = false;
    }
  } else if (name == "pf" && (b & 0x10)) {
    s.pf.model = "sir";
  }
  pipeline::SequencerParams sp;
  const uint8_t c = in.u8();
  const bool with_gt = c % 2 == 0;
  if (!with_gt) sp.init.mode = "config";
  // A forward jump of the stamps longer than this restarts the run instead of being bridged: a bridge hands the
  // estimator an epoch per period of the gap at once (up to 100 graph nodes for the default 10 s), whatever
  // max_advance_s says. The bridge itself is fuzzed at length in fuzz_estimator_input.cpp.
  sp.max_imu_bridge_s = 0.5;
  if (s.graph.smoother_window_s > 0.0 && (c & 0x40)) s.graph.keep_history = true;  // refine_history's replay
  // At most 1..4 epochs: enough for the first updates, a recovery and the refinement, cheap enough for many inputs.
  const size_t max_updates = 1 + (c >> 1) % 4;
  size_t updates = 0;  // over resets and recoveries (InputSequencer::updates() starts again at a reset)
  pipeline::SequencerEvents ev;
  ev.update = [&updates](const StreamUpdate&, const Epoch&) { ++updates; };
  try {
    pipeline::InputSequencer seq(
        sp, [&] { return std::shared_ptr<StreamEstimator>(pipeline::makeEstimator(name, s)); }, ev);
    fuzz::FeedOptions o;
    o.max_events = 200;
    // A coarse IMU (40 Hz, four pieces per epoch): the estimators' cost is per piece.
    o.step_s = 0.025;
    o.operations = (c & 0x20) != 0;
    for (const auto& st : kStations) o.stations.push_back(st.bs);
    o.stop = [&] { return updates >= max_updates; };
    o.max_advance_s = 2.0;  // at most about 20 epochs, whenever the hold hands them over
    feed(in, seq, o);
    seq.finish();
    for (const auto& x : seq.trajectory())
      if (!x.pose.p_body_in_world.allFinite() || !x.pose.R_world_body.allFinite()) {
        std::fprintf(stderr, "non-finite state at t=%g (%s)\n", x.t_s, name.c_str());
        std::abort();
      }
  } catch (const std::exception& ex) {
    // The input path's contract: bad samples and ranges are rejected and counted, never thrown.
    std::fprintf(stderr, "exception from the input path: %s\n", ex.what());
    std::abort();
  }
  return 0;
}
