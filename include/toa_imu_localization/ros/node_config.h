/// @file node_config.h
/// @brief Parameter structs of the nodes, read from the private namespace with every problem listed.
///        Key names, units and defaults are those of config/estimator.yaml and config/toa_generator.yaml.
#pragma once

#include <string>
#include <vector>

#include "toa_imu_localization/sim/faults.h"
#include "toa_imu_localization/input/ground_truth_buffer.h"
#include "toa_imu_localization/estimation/estimator.h"
#include "toa_imu_localization/estimation/stream_estimators.h"
#include "toa_imu_localization/input/input_sequencer.h"
#include "toa_imu_localization/radio/toa_generator.h"
#include "toa_imu_localization/ros/ground_truth_input.h"
#include "toa_imu_localization/ros/param_reader.h"

namespace til {
namespace ros_layer {

/// Base-station selection shared by both nodes (the same file, so that both see the same positions).
struct BaseStationSelection {
  std::string bs_file;             ///< deployment file; config/base_stations.yaml of the package (packageShareDir()) by default
  int num_bs = 0;                  ///< the first K stations of bs_file, 0: all (ignored when bs_ids is set)
  std::vector<int> bs_ids;         ///< explicit list of ids, e.g. [1, 2, 4]
  void read(ParamReader& r);
  /// The selected stations (problems go to r).
  std::vector<radio::RadioBaseStation> load(ParamReader& r) const;
};

struct ToaGeneratorNodeConfig {
  radio::ToaGeneratorConfig generator;  ///< scenario, mode, BSs, seed, rate, antenna offset
  std::string scenario_dir;
  std::string scenario = "mmmagic_indoor_los";
  std::string mode = "paper";
  int seed = 1;
  BaseStationSelection bss;
  GroundTruthInputConfig gt;
  std::string frame_id = "map";
  std::string toa_topic = "/toa";
  std::string truth_topic = "/toa_truth";
  double max_gt_gap_s = pipeline::kMaxGtGapS;         ///< an epoch whose bracketing ground-truth poses are further apart is skipped
  double reset_on_time_jump_s = 1.0;  ///< a ground-truth stamp this far back restarts the epoch grid
  double missing_topic_warn_s = 5.0;
  std::string faults;                 ///< fault spec (sim/faults.h) applied to the published ranges; "" none
  pipeline::FaultSpec fault_spec;     ///< parsed from faults
  /// Reads every key; returns the problems (empty: ready).
  std::vector<std::string> read(ParamReader& r);
};

/// estimator_node, pf_node and eskf_node (config/estimator.yaml, pf.yaml, eskf.yaml): the estimator's own
/// parameters plus the keys they share (base stations, ground-truth input, topics and frames, initialisation, IMU
/// holding, queues, time jumps, failures, idle exit, outputs).
struct EstimatorNodeConfig {
  std::string estimator = "graph";    ///< graph | pf | eskf (fixed by the node's main, not a parameter)
  BaseStationSelection bss;
  GroundTruthInputConfig gt;
  bool use_ground_truth = true;       ///< subscribe to ground truth (initial state, GT path, ATE at shutdown)
  std::string imu_topic = "/imu0";
  std::string toa_topic = "/toa";
  /// graph only: downward ranges (sensor_msgs/Range, e.g. a time-of-flight sensor under the vehicle) for the
  /// height factor (max_height_range_m, height_sigma_m); "": not subscribed.
  std::string height_topic;
  int height_queue_size = 2000;
  std::string map_frame = "map";
  std::string base_frame = "base_link";
  std::string odometry_topic = "odometry";
  std::string status_topic = "estimator_status";
  bool publish_tf = true;
  /// The estimator's parameters (graph, pf or eskf; the final refinement is the key final_refine_iterations),
  /// built by pipeline::makeEstimator as in the offline runs.
  pipeline::EstimatorSettings est;
  pipeline::SequencerParams seq;      ///< init_mode, initial_*, toa_rate_hz, toa_wait_s, reset_on_time_jump_s, ...
  int imu_queue_size = 40000;
  int toa_queue_size = 2000;
  /// The worker that runs the estimator (pipeline::AsyncSequencerOptions): woken after this many IMU samples (or
  /// at once by a TOA), and niced this much below the callbacks, so that the IMU-rate odometry waits for neither.
  int worker_wake_after_imu = 10;
  int worker_nice = 5;
  /// The callbacks' thread (the IMU's odometry among them) at this real-time priority (Linux SCHED_FIFO, 1..99)
  /// while the IMU arrives at real time (its stamps advance at most 1.5x as fast as the wall clock over half a
  /// second: AsyncSequencer::imuAtRealTime), so that other processes' work does not preempt a callback; at a faster playback it runs at the
  /// normal priority, leaving the CPUs to the worker and the TOA source. 0: always the normal priority. Without the
  /// privilege (root, CAP_SYS_NICE or an rtprio limit) the node says so once and goes on at the normal priority.
  int callback_realtime_priority = 10;
  double missing_topic_warn_s = 5.0;
  double exit_when_idle_s = 0.0;      ///< > 0: finish and shut down after this much wall time without IMU
  std::string output_dir;             ///< "": write nothing at shutdown
  // graph
  std::string path_topic = "path";
  std::string gt_path_topic = "ground_truth_path";
  std::string markers_topic = "markers";
  double path_rate_hz = 2.0;
  bool write_problem = false;         ///< also write output_dir/problem/ (docs/problem_format.md)
  double covariance_sigma_scale = 3.0;  ///< ellipsoid = this many sigmas
  // filters; defaults set by read(): base_frame base_link_<estimator>, odometry_topic <estimator>/odometry,
  // status_topic <estimator>/status
  std::string particles_topic;        ///< pf only; default pf/particles
  int particles_published = 500;      ///< pf only: at most this many particles in the PoseArray (evenly strided)
  /// Reads every key of the named estimator (graph | pf | eskf); returns the problems (empty: ready).
  std::vector<std::string> read(ParamReader& r, const std::string& estimator_name);
};

/// The package's directory for default config paths (bs_file, scenario_dir): the installed share directory when
/// run from an install space, the source tree from a devel space.
std::string packageShareDir();

}  // namespace ros_layer
}  // namespace til
