#include "toa_imu_localization/ros/estimator_node.h"

#include <diagnostic_msgs/DiagnosticArray.h>

#include <cstdio>
#include <stdexcept>

#include "toa_imu_localization/ros/conversions.h"
#include "toa_imu_localization/ros/reconfigure.h"

namespace til {
namespace ros_layer {

std::unique_ptr<EstimatorOutputs> makeOutputs(EstimatorNode& node, ros::NodeHandle& nh);  // estimator_outputs.cpp

EstimatorNode::EstimatorNode(ros::NodeHandle& nh, ros::NodeHandle& pnh, const std::string& estimator)
    : name_(estimator == "graph" ? "estimator_node" : estimator + "_node") {
  ParamReader r(pnh);
  if (!cfg_.read(r, estimator).empty()) throw std::invalid_argument(r.report());
  out_ = makeOutputs(*this, nh);
  pipeline::SequencerEvents ev;
  const std::string n = name_;
  ev.warn = [n](const std::string& w) { ROS_WARN("%s: %s", n.c_str(), w.c_str()); };
  ev.initialized = [this](const NavState& x0) {
    ROS_INFO("%s: initialised (%s) at t=%.3f, p = (%.3f, %.3f, %.3f), v = (%.3f, %.3f, %.3f)", name_.c_str(),
             cfg_.seq.init.mode.c_str(), x0.t_s, x0.pose.p_body_in_world.x(), x0.pose.p_body_in_world.y(),
             x0.pose.p_body_in_world.z(), x0.v_world.x(), x0.v_world.y(), x0.v_world.z());
  };
  ev.update = [this](const StreamUpdate& u, const Epoch& e) {
    out_->update(u, e);
    publishStatus(u);
  };
  ev.imu = [this](const ImuSample& s) { out_->imu(s); };
  seq_ = std::make_unique<pipeline::InputSequencer>(cfg_.seq, [this] { return out_->make(); }, ev);
  status_pub_ = nh.advertise<diagnostic_msgs::DiagnosticArray>(cfg_.status_topic, 50);
  imu_sub_ = nh.subscribe(cfg_.imu_topic, uint32_t(cfg_.imu_queue_size), &EstimatorNode::onImu, this,
                          ros::TransportHints().tcpNoDelay());
  toa_sub_ = nh.subscribe(cfg_.toa_topic, uint32_t(cfg_.toa_queue_size), &EstimatorNode::onToa, this,
                          ros::TransportHints().tcpNoDelay());
  imu_watch_ = std::make_unique<TopicWatch>(imu_sub_.getTopic(), cfg_.missing_topic_warn_s);
  toa_watch_ = std::make_unique<TopicWatch>(toa_sub_.getTopic(), cfg_.missing_topic_warn_s);
  if (cfg_.use_ground_truth) {
    gt_watch_ = std::make_unique<TopicWatch>(cfg_.gt.topic, cfg_.missing_topic_warn_s);
    gt_in_ = std::make_unique<GroundTruthInput>(nh, cfg_.gt, [this](const StampedPose& p) {
      gt_watch_->received();
      guarded("ground truth", [&] { seq_->addGroundTruth(p); });
    });
  }
  health_timer_ = nh.createWallTimer(ros::WallDuration(0.5), [this](const ros::WallTimerEvent&) { checkHealth(); });
  const auto g = seq_->estimator().gridParams();
  ROS_INFO("%s: %s, %zu BSs, epochs at %.1f Hz, init %s, IMU %s, TOA %s, frames %s -> %s", name_.c_str(),
           estimator.c_str(), g.base_stations.size(), g.rate_hz, cfg_.seq.init.mode.c_str(), imu_sub_.getTopic().c_str(),
           toa_sub_.getTopic().c_str(), cfg_.map_frame.c_str(), cfg_.base_frame.c_str());
}

EstimatorNode::~EstimatorNode() = default;

void EstimatorNode::applyParams(const EstimatorNodeConfig& next) {
  copyRuntimeParams(next, &cfg_);  // estimators made later (resets, recoveries) take them from cfg_
  out_->retune();
}

// Any exception in a callback is counted, logged, and ends the run with the outputs written (the estimator's own
// failures are handled, and survived, inside the sequencer).
template <class F>
void EstimatorNode::guarded(const char* where, F&& f) {
  if (stopping_) return;
  try {
    f();
  } catch (const std::exception& e) {
    ++callback_errors_;
    ROS_ERROR("%s: %s callback failed: %s; writing the outputs and stopping", name_.c_str(), where, e.what());
    stopping_ = true;
  }
  if (!stopping_ && seq_->failed()) {
    ROS_ERROR("%s: the estimator cannot go on (%s); writing the outputs and stopping", name_.c_str(),
              seq_->lastError().c_str());
    stopping_ = true;
  }
  if (stopping_) {
    finish();
    ros::shutdown();
  }
}

void EstimatorNode::onImu(const sensor_msgs::ImuConstPtr& m) {
  const ros::WallTime t_cb = ros::WallTime::now();
  last_imu_wall_ = t_cb;
  imu_watch_->received();
  imu_seq_.add(m->header.seq);
  guarded("IMU", [&] { seq_->addImu(fromMsg(*m)); });
  const double ms = msSince(t_cb);
  imu_cb_total_ms_ += ms;
  imu_cb_max_ms_ = std::max(imu_cb_max_ms_, ms);
}

void EstimatorNode::onToa(const toa_imu_localization::ToaRangeArrayConstPtr& m) {
  toa_watch_->received();
  toa_seq_.add(m->header.seq);
  if (m->header.frame_id != cfg_.map_frame && node_rejects_.add("toa_frame"))
    ROS_WARN("%s: TOA frame '%s' is not the map frame '%s' (used as is) (toa_frame, %zu so far)", name_.c_str(),
             m->header.frame_id.c_str(), cfg_.map_frame.c_str(), node_rejects_.count("toa_frame"));
  guarded("TOA", [&] { seq_->addRanges(toSeconds(m->header.stamp), fromMsg(*m)); });
}

void EstimatorNode::publishStatus(const StreamUpdate& u) {
  if (status_pub_.getNumSubscribers() == 0) return;
  diagnostic_msgs::DiagnosticArray d;
  d.header.stamp = stampOf(u.t_s);
  diagnostic_msgs::DiagnosticStatus st;
  st.name = name_ + ": update";
  st.hardware_id = "toa_imu_localization";
  st.level = u.status == "ok"       ? diagnostic_msgs::DiagnosticStatus::OK
             : u.status == "failed" ? diagnostic_msgs::DiagnosticStatus::ERROR
                                    : diagnostic_msgs::DiagnosticStatus::WARN;
  st.message = u.status;
  auto kv = [&](const std::string& k, const std::string& v) {
    diagnostic_msgs::KeyValue e;
    e.key = k;
    e.value = v;
    st.values.push_back(e);
  };
  kv("epoch", std::to_string(u.epoch));
  kv("num_ranges", std::to_string(u.num_ranges));
  kv("update_ms", std::to_string(u.time_ms));
  kv("rejected_inputs", std::to_string(seq_->rejectedTotal() + node_rejects_.total()));
  for (const auto& c : seq_->rejected()) kv("rejected_" + c.first, std::to_string(c.second));
  kv("errors", std::to_string(seq_->errors() + callback_errors_));
  kv("imu_messages", std::to_string(imu_seq_.messages));
  kv("imu_dropped", std::to_string(imu_seq_.gaps));
  kv("toa_dropped", std::to_string(toa_seq_.gaps));
  kv("imu_held", std::to_string(seq_->imuHeld()));
  kv("ranges_late", std::to_string(seq_->lateRanges()));
  kv("imu_callback_max_ms", std::to_string(imu_cb_max_ms_));
  for (const auto& e : seq_->estimator().diagnostics()) kv(e.first, std::to_string(e.second));
  d.status.push_back(st);
  status_pub_.publish(d);
}

void EstimatorNode::checkHealth() {
  imu_watch_->check();
  toa_watch_->check();
  if (gt_watch_ && cfg_.seq.init.mode == "ground_truth" && !seq_->initialized()) gt_watch_->check();
  if (cfg_.exit_when_idle_s > 0 && imu_seq_.messages > 0 && !finished_ &&
      (ros::WallTime::now() - last_imu_wall_).toSec() > cfg_.exit_when_idle_s) {
    ROS_INFO("%s: no IMU for %.1f s: finishing", name_.c_str(), cfg_.exit_when_idle_s);
    finish();
    ros::shutdown();
  }
}

pipeline::RunRecord EstimatorNode::record() const {
  // The sequencer's record (a filter has no smoothing: its own estimates are both trajectories) and the node's counts.
  pipeline::RunRecord rec = seq_->record();
  for (const auto& kv : node_rejects_.counts()) rec.rejected["node_" + kv.first] += kv.second;
  rec.extra["imu_messages"] = double(imu_seq_.messages);
  rec.extra["toa_messages"] = double(toa_seq_.messages);
  rec.extra["imu_dropped"] = double(imu_seq_.gaps);
  rec.extra["toa_dropped"] = double(toa_seq_.gaps);
  rec.extra["errors"] += double(callback_errors_);
  rec.extra["failed"] = (seq_->failed() || callback_errors_ > 0) ? 1.0 : 0.0;
  rec.extra["exit_code"] = double(exit_code_);
  rec.extra["imu_callback_max_ms"] = imu_cb_max_ms_;
  rec.extra["imu_callback_mean_ms"] = imu_seq_.messages ? imu_cb_total_ms_ / double(imu_seq_.messages) : 0.0;
  return rec;
}

int EstimatorNode::finish() {
  if (finished_) return exit_code_;
  finished_ = true;
  try {
    seq_->finish();
    out_->finish();
  } catch (const std::exception& e) {
    ++callback_errors_;
    ROS_ERROR("%s: finishing failed: %s (writing what there is)", name_.c_str(), e.what());
  }
  const size_t errors = seq_->errors() + callback_errors_;
  exit_code_ = errors > 0 || seq_->failed() ? 1 : 0;
  if (!seq_->initialized()) {
    std::printf("%s: finished without initialising (IMU %zu, TOA %zu messages received)\n", name_.c_str(),
                imu_seq_.messages, toa_seq_.messages);
    std::fflush(stdout);
    return exit_code_;
  }
  const auto rec = record();
  pipeline::RunSummary s;
  try {
    s = cfg_.output_dir.empty() ? pipeline::summarize(rec) : pipeline::writeRunReport(cfg_.output_dir, rec);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: cannot write the outputs: %s\n", name_.c_str(), e.what());
    s = pipeline::summarize(rec);
    exit_code_ = 1;
  }
  std::printf("%s: %zu updates; IMU %zu msgs (%zu dropped), TOA %zu msgs (%zu dropped), %zu rejected inputs, "
              "%zu resets, %zu errors%s\n",
              name_.c_str(), seq_->online().size(), imu_seq_.messages, imu_seq_.gaps, toa_seq_.messages, toa_seq_.gaps,
              seq_->rejectedTotal(), seq_->resets(), errors, seq_->failed() ? " (the estimator gave up)" : "");
  if (errors > 0) std::printf("%s: last error: %s\n", name_.c_str(), seq_->lastError().c_str());
  std::printf("%s: update time median %.3f ms, p95 %.3f ms, max %.3f ms; IMU callback max %.3f ms\n", name_.c_str(),
              s.timing_median_ms, s.timing_p95_ms, s.timing_max_ms, imu_cb_max_ms_);
  if (s.has_ate)
    std::printf("ATE smoothed %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\nATE online   %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n",
                s.ate_smoothed_m, s.rmse_xyz_smoothed_m.x(), s.rmse_xyz_smoothed_m.y(), s.rmse_xyz_smoothed_m.z(),
                s.ate_online_m, s.rmse_xyz_online_m.x(), s.rmse_xyz_online_m.y(), s.rmse_xyz_online_m.z());
  if (!cfg_.output_dir.empty())
    std::printf("trajectories: %s/smoothed_tum.txt %s/online_tum.txt (metrics.json, timing.json, groundtruth_tum.txt)\n",
                cfg_.output_dir.c_str(), cfg_.output_dir.c_str());
  std::fflush(stdout);
  return exit_code_;
}

int runEstimatorNode(int argc, char** argv, const char* node_name, const std::string& estimator) {
  ros::init(argc, argv, node_name);
  ros::NodeHandle nh, pnh("~");
  std::unique_ptr<EstimatorNode> node;
  try {
    node = std::make_unique<EstimatorNode>(nh, pnh, estimator);
  } catch (const std::exception& e) {
    ROS_FATAL("%s cannot start: %s", node_name, e.what());
    return 1;
  }
  const auto reconfigure = startReconfigure(*node, pnh);
  ros::spin();
  // After Ctrl-C, roslaunch's shutdown, the idle exit or a failure: final refinement and the output files.
  const int rc = node->finish();
  // stderr, not rosconsole: ros::shutdown() has run.
  if (rc != 0) std::fprintf(stderr, "%s: exiting with code %d (a failure during the run; outputs written)\n", node_name, rc);
  return rc;
}

}  // namespace ros_layer
}  // namespace til
