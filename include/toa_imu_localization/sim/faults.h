/// @file faults.h
/// @brief Fault injection for robustness runs (scripts/fault_suite, offline_run --fault): range outliers, base
///        station outages, IMU gaps (fixed and random), dropped IMU samples, ground-truth gaps, shuffled message
///        order. One spec, one
///        seeded implementation, applied to a recorded flight before it is fed to an estimator (offline) or to the
///        ranges a generator publishes (ROS).
///
/// Spec text: comma-separated items, times in seconds from the flight's first ground-truth pose:
///   outliers=F:MIN:MAX       add U(MIN, MAX) m to a fraction F of the ranges (e.g. outliers=0.2:2:20)
///   outage=ID+ID@START:DUR   no ranges from these base stations during [START, START + DUR)
///   imu_gap=START:DUR        no IMU samples during [START, START + DUR) (repeatable)
///   random_imu_gaps=N:MIN:MAX  N gaps of U(MIN, MAX) s at uniformly drawn starts
///   gt_gap=START:DUR         no ground-truth poses during [START, START + DUR) (repeatable)
///   shuffle_imu=F            swap a fraction F of adjacent IMU sample pairs (messages out of order)
///   drop_imu=F               drop a fraction F of the IMU samples at random (an overloaded subscriber queue)
///   seed=N                   the random stream (default 1)
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "toa_imu_localization/io/dataset_io.h"

namespace til {
namespace pipeline {

struct TimeWindow {
  double start_s = 0.0, duration_s = 0.0;  ///< relative to the flight's start
  bool contains(double t_rel) const { return t_rel >= start_s && t_rel < start_s + duration_s; }
};

struct FaultSpec {
  double outlier_fraction = 0.0, outlier_min_m = 2.0, outlier_max_m = 20.0;
  std::vector<int> outage_bs;
  TimeWindow outage;
  std::vector<TimeWindow> imu_gaps, gt_gaps;
  int random_imu_gaps = 0;
  double random_gap_min_s = 0.1, random_gap_max_s = 1.65;
  double shuffle_imu_fraction = 0.0;
  double drop_imu_fraction = 0.0;
  std::uint64_t seed = 1;

  /// Parse the spec text (see the file comment); throws std::invalid_argument naming the item that is wrong.
  static FaultSpec parse(const std::string& text);
  bool empty() const;
  /// The spec as text again (for reports).
  std::string str() const;
};

/// What applying a spec removed or changed (the report's "faults" section).
struct FaultCounts {
  size_t imu_removed = 0, imu_swapped = 0, gt_removed = 0, ranges_outlier = 0, ranges_outage = 0;
  std::vector<TimeWindow> imu_gaps;  ///< every IMU gap applied (fixed and drawn), relative to t0
};

/// Remove IMU and ground-truth samples inside the gaps and swap IMU pairs; t0_s is the flight's start (first
/// ground-truth pose before any fault). Random gaps are drawn inside the flight, from the spec's seed.
FaultCounts applyToDataset(const FaultSpec& spec, double t0_s, Dataset* data);
/// Outliers and outages on ranges (in place; outage ranges are removed). Adds to counts.
void applyToRanges(const FaultSpec& spec, double t0_s, std::vector<RangeMeasurement>* ranges, FaultCounts* counts);

/// applyToRanges one epoch at a time (the TOA generator node): the random stream carries over between calls, so
/// feeding a series epoch by epoch in order gives exactly applyToRanges on the whole series.
class RangeFaults {
 public:
  RangeFaults(const FaultSpec& spec, double t0_s);
  void apply(std::vector<RangeMeasurement>* ranges, FaultCounts* counts);

 private:
  FaultSpec spec_;
  double t0_s_;
  std::mt19937_64 rng_;
};

}  // namespace pipeline
}  // namespace til
