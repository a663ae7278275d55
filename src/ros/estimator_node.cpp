#include "toa_imu_localization/ros/estimator_node.h"

#include <diagnostic_msgs/DiagnosticArray.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <future>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#ifdef __linux__
#include <pthread.h>
#include <sched.h>
#endif

#include "toa_imu_localization/common/machine_info.h"
#include "toa_imu_localization/eval/run_report.h"
#include "toa_imu_localization/eval/statistics.h"
#include "toa_imu_localization/io/json_io.h"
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
  ev.update = [this](const StreamUpdate& u, const Epoch& e) {  // worker thread
    out_->update(u, e);
    publishStatus(u);
  };
  pipeline::AsyncSequencerOptions ao;
  ao.odometry = pipeline::ImuOdometryParams::from(cfg_.est.graph);
  ao.odometry.reset_on_time_jump_s = cfg_.seq.reset_on_time_jump_s;
  ao.on_stop = [this](const std::string& why) { stop(why); };
  ao.wake_after_imu = size_t(cfg_.worker_wake_after_imu);  // the odometry's latency first (docs/ros.md, Real time)
  ao.worker_nice = cfg_.worker_nice;
  // A TOA stream silent for toa_wait_s of wall time is not live: at 1x that releases nothing earlier or later than
  // the IMU-time wait; at a fast playback the samples wait for epochs still on their way (docs/ros.md, Real time).
  ao.toa_silence_s = cfg_.seq.toa_wait_s;
  seq_ = std::make_unique<pipeline::AsyncSequencer>(cfg_.seq, [this] { return out_->make(); }, ev, ao);
  status_pub_ = nh.advertise<diagnostic_msgs::DiagnosticArray>(cfg_.status_topic, 50);
  imu_sub_ = nh.subscribe(cfg_.imu_topic, uint32_t(cfg_.imu_queue_size), &EstimatorNode::onImu, this,
                          ros::TransportHints().tcpNoDelay());
  toa_sub_ = nh.subscribe(cfg_.toa_topic, uint32_t(cfg_.toa_queue_size), &EstimatorNode::onToa, this,
                          ros::TransportHints().tcpNoDelay());
  imu_watch_ = std::make_unique<TopicWatch>(imu_sub_.getTopic(), cfg_.missing_topic_warn_s);
  toa_watch_ = std::make_unique<TopicWatch>(toa_sub_.getTopic(), cfg_.missing_topic_warn_s);
  if (!cfg_.height_topic.empty()) {
    height_sub_ = nh.subscribe(cfg_.height_topic, uint32_t(cfg_.height_queue_size), &EstimatorNode::onHeight, this,
                               ros::TransportHints().tcpNoDelay());
    height_watch_ = std::make_unique<TopicWatch>(height_sub_.getTopic(), cfg_.missing_topic_warn_s);
  }
  if (cfg_.use_ground_truth) {
    gt_watch_ = std::make_unique<TopicWatch>(cfg_.gt.topic, cfg_.missing_topic_warn_s);
    gt_in_ = std::make_unique<GroundTruthInput>(nh, cfg_.gt, [this](const StampedPose& p) {
      gt_watch_->received();
      guarded("ground truth", [&] { seq_->addGroundTruth(p); });
    });
  }
  {
    ros::NodeHandle op_pnh(pnh), op_nh(nh);
    op_pnh.setCallbackQueue(&op_queue_);
    op_nh.setCallbackQueue(&op_queue_);
    reset_srv_ = op_pnh.advertiseService("reset", &EstimatorNode::onReset, this);
    set_pose_srv_ = op_pnh.advertiseService("set_pose", &EstimatorNode::onSetPose, this);
    get_state_srv_ = op_pnh.advertiseService("get_state", &EstimatorNode::onGetState, this);
    initialpose_sub_ = op_nh.subscribe("/initialpose", 2, &EstimatorNode::onInitialPose, this);
    op_spinner_ = std::make_unique<ros::AsyncSpinner>(1, &op_queue_);
    op_spinner_->start();
  }
  health_timer_ = nh.createWallTimer(ros::WallDuration(0.5), [this](const ros::WallTimerEvent&) { checkHealth(); });
  const auto g = seq_->withSequencer([](pipeline::InputSequencer& q) { return q.estimator().gridParams(); });
  ROS_INFO("%s: %s, %zu BSs, epochs at %.1f Hz, init %s, IMU %s, TOA %s, frames %s -> %s", name_.c_str(),
           estimator.c_str(), g.base_stations.size(), g.rate_hz, cfg_.seq.init.mode.c_str(), imu_sub_.getTopic().c_str(),
           toa_sub_.getTopic().c_str(), cfg_.map_frame.c_str(), cfg_.base_frame.c_str());
}

EstimatorNode::~EstimatorNode() {
  if (op_spinner_) op_spinner_->stop();
  if (seq_) seq_->finish();  // the worker ends before the outputs it calls are destroyed
}

// The worker stopped feeding input (an exception in a consumer, or the estimator gave up): the run ends with the
// outputs written (finish() after ros::spin() returns). Worker thread.
void EstimatorNode::stop(const std::string& why) {
  if (stopping_.exchange(true)) return;
  ROS_ERROR("%s: %s; writing the outputs and stopping", name_.c_str(), why.c_str());
  ros::shutdown();
}

std::string EstimatorNode::applyParams(const EstimatorNodeConfig& next) {
  // On the worker thread, between two updates: the estimator and the worker's reads of cfg_ are its own.
  return operate([this, next](pipeline::InputSequencer&) {
    copyRuntimeParams(next, &cfg_);  // estimators made later (resets, recoveries) take them from cfg_
    out_->retune();
  });
}

// Any exception in a callback is counted, logged, and ends the run with the outputs written (the estimator's own
// failures are handled, and survived, inside the sequencer).
template <class F>
void EstimatorNode::guarded(const char* where, F&& f) {
  if (stopping_ || finished_) return;
  try {
    f();
  } catch (const std::exception& e) {
    ++callback_errors_;
    ROS_ERROR("%s: %s callback failed: %s; writing the outputs and stopping", name_.c_str(), where, e.what());
    stopping_ = true;
    ros::shutdown();
  }
}

void EstimatorNode::onImu(const sensor_msgs::ImuConstPtr& m) {
  // Latency: from the callback's start (the message taken from the subscriber queue) to the odometry published.
  const ros::WallTime t_cb = ros::WallTime::now();
  last_imu_wall_ = t_cb;
  pacePriority();
  imu_watch_->received();
  {
    std::lock_guard<std::mutex> l(stats_mu_);
    imu_seq_.add(m->header.seq);
  }
  guarded("IMU", [&] {
    const auto o = seq_->addImu(fromMsg(*m));
    if (!o || !out_->imuRateOdometry()) return;
    out_->odometry(*o);
    const double ms = msSince(t_cb);
    std::lock_guard<std::mutex> l(odom_mu_);
    // The bag started again (the sequencer's time-jump reset drops the run so far): so does the odometry record.
    if (!odom_traj_.empty() && o->state.t_s < odom_traj_.back().t_s - cfg_.seq.reset_on_time_jump_s) odom_traj_.clear();
    odom_traj_.push_back(pipeline::toStamped(o->state.t_s, o->state.pose));
    odom_latency_ms_.push_back(ms);
    odom_latency_max_ms_ = std::max(odom_latency_max_ms_, ms);
  });
  const double ms = msSince(t_cb);
  std::lock_guard<std::mutex> l(stats_mu_);
  imu_cb_total_ms_ += ms;
  imu_cb_max_ms_ = std::max(imu_cb_max_ms_, ms);
}

void EstimatorNode::onToa(const toa_imu_localization::ToaRangeArrayConstPtr& m) {
  toa_watch_->received();
  {
    std::lock_guard<std::mutex> l(stats_mu_);
    toa_seq_.add(m->header.seq);
    if (m->header.frame_id != cfg_.map_frame && node_rejects_.add("toa_frame"))
      ROS_WARN("%s: TOA frame '%s' is not the map frame '%s' (used as is) (toa_frame, %zu so far)", name_.c_str(),
               m->header.frame_id.c_str(), cfg_.map_frame.c_str(), node_rejects_.count("toa_frame"));
  }
  guarded("TOA", [&] { seq_->addRanges(toSeconds(m->header.stamp), fromMsg(*m)); });
}

void EstimatorNode::onHeight(const sensor_msgs::RangeConstPtr& m) {
  height_watch_->received();
  std::string why;
  const auto h = heightFromMsg(*m, cfg_.est.graph.height_sigma_m, &why);
  {
    std::lock_guard<std::mutex> l(stats_mu_);
    height_seq_.add(m->header.seq);
    if (!h && node_rejects_.add("height_out_of_range"))
      ROS_WARN("%s: downward range not used: %s (height_out_of_range, %zu so far)", name_.c_str(), why.c_str(),
               node_rejects_.count("height_out_of_range"));
  }
  if (h) guarded("downward range", [&] { seq_->addHeight(*h); });
}

// Worker thread (inside the update event: the sequencer is the worker's).
namespace {

// The pose of a PoseWithCovariance, or the problem naming the field. planar (RViz "2D Pose Estimate"): only x, y
// and yaw are given (their 3x3 covariance is checked), z, roll and pitch are taken from current.
std::string checkPose(const geometry_msgs::PoseWithCovarianceStamped& m, const std::string& map_frame, bool planar,
                      const Pose3& current, Pose3* out) {
  auto num = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", v);
    return std::string(b);
  };
  if (!m.header.frame_id.empty() && m.header.frame_id != map_frame)
    return "pose.header.frame_id '" + m.header.frame_id + "' is not the map frame '" + map_frame + "'";
  const auto& p = m.pose.pose.position;
  const auto& q = m.pose.pose.orientation;
  const std::pair<const char*, double> fields[] = {{"position.x", p.x}, {"position.y", p.y}, {"position.z", p.z},
                                                   {"orientation.x", q.x}, {"orientation.y", q.y},
                                                   {"orientation.z", q.z}, {"orientation.w", q.w}};
  for (const auto& f : fields)
    if (!std::isfinite(f.second)) return std::string("pose.pose.") + f.first + " is not finite (" + num(f.second) + ")";
  const double qn = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
  // A quaternion off unit length by more than 1e-3 is not a rounding of one: refused rather than guessed.
  if (std::abs(qn - 1.0) > 1e-3) return "pose.pose.orientation is not a unit quaternion (norm " + num(qn) + ")";
  Mat6 C;
  for (int i = 0; i < 36; ++i) {
    if (!std::isfinite(m.pose.covariance[i]))
      return "pose.covariance[" + std::to_string(i) + "] is not finite (" + num(m.pose.covariance[i]) + ")";
    C(i / 6, i % 6) = m.pose.covariance[i];
  }
  for (int i = 0; i < 6; ++i)
    for (int j = i + 1; j < 6; ++j)
      if (std::abs(C(i, j) - C(j, i)) > 1e-9 * std::max(1.0, std::abs(C(i, j))))
        return "pose.covariance is not symmetric ([" + std::to_string(6 * i + j) + "] != [" + std::to_string(6 * j + i) + "])";
  const std::vector<int> idx = planar ? std::vector<int>{0, 1, 5} : std::vector<int>{0, 1, 2, 3, 4, 5};
  MatX S(idx.size(), idx.size());
  for (size_t i = 0; i < idx.size(); ++i)
    for (size_t j = 0; j < idx.size(); ++j) S(i, j) = C(idx[i], idx[j]);
  const double lmin = Eigen::SelfAdjointEigenSolver<MatX>(S).eigenvalues().minCoeff();
  if (!(lmin > 0.0))
    return std::string("pose.covariance") + (planar ? " (x, y, yaw block)" : "") +
           " is not positive definite (smallest eigenvalue " + num(lmin) + ")";
  const Mat3 R = Quat(q.w, q.x, q.y, q.z).normalized().toRotationMatrix();
  if (!planar) {
    *out = Pose3{R, Vec3(p.x, p.y, p.z)};
    return "";
  }
  // ZYX: R = Rz(yaw) Ry(pitch) Rx(roll); the given yaw with the current roll and pitch.
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  const Mat3& Rc = current.R_world_body;
  const double pitch = std::asin(std::clamp(-Rc(2, 0), -1.0, 1.0)), roll = std::atan2(Rc(2, 1), Rc(2, 2));
  out->R_world_body = (Eigen::AngleAxisd(yaw, Vec3::UnitZ()) * Eigen::AngleAxisd(pitch, Vec3::UnitY()) *
                       Eigen::AngleAxisd(roll, Vec3::UnitX())).toRotationMatrix();
  out->p_body_in_world = Vec3(p.x, p.y, current.p_body_in_world.z());
  return "";
}

}  // namespace

std::string EstimatorNode::operate(const std::function<void(pipeline::InputSequencer&)>& op) {
  if (finished_ || stopping_) return "the node is shutting down";
  auto fut = seq_->post(op);
  // The worker takes it after the input queued before: normally within one update (milliseconds).
  if (fut.wait_for(std::chrono::seconds(10)) != std::future_status::ready)
    return "the estimator did not take the request within 10 s (it is still queued)";
  try {
    fut.get();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

bool EstimatorNode::onReset(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
  const std::string e = operate([](pipeline::InputSequencer& s) { s.restart("reset service"); });
  res.success = e.empty();
  res.message = e.empty() ? "restarted (init_mode " + cfg_.seq.init.mode + "), the trajectory so far kept" : e;
  ROS_INFO("%s: ~reset: %s", name_.c_str(), res.message.c_str());
  return true;
}

bool EstimatorNode::onSetPose(toa_imu_localization::SetPose::Request& req,
                              toa_imu_localization::SetPose::Response& res) {
  Pose3 pose;
  std::string e = checkPose(req.pose, cfg_.map_frame, false, Pose3{}, &pose);
  if (e.empty())
    e = operate([pose](pipeline::InputSequencer& s) { s.setPose(pose, "set_pose service"); });
  res.success = e.empty();
  res.message = e.empty() ? "re-initialised at the given pose from the next TOA epoch" : "refused: " + e;
  if (e.empty())
    ROS_INFO("%s: ~set_pose: p = (%.3f, %.3f, %.3f)", name_.c_str(), pose.p_body_in_world.x(),
             pose.p_body_in_world.y(), pose.p_body_in_world.z());
  else
    ROS_WARN("%s: ~set_pose %s", name_.c_str(), res.message.c_str());
  return true;
}

void EstimatorNode::onInitialPose(const geometry_msgs::PoseWithCovarianceStampedConstPtr& m) {
  nav_msgs::Odometry o;
  Vec6 bias;
  Pose3 current;
  if (out_->lastOdometry(&o, &bias)) current = pipeline::toPose3(fromMsg(o));
  Pose3 pose;
  std::string e = checkPose(*m, cfg_.map_frame, true, current, &pose);
  if (e.empty()) e = operate([pose](pipeline::InputSequencer& s) { s.setPose(pose, "/initialpose"); });
  if (e.empty())
    ROS_INFO("%s: /initialpose: x %.3f y %.3f (z, roll, pitch kept)", name_.c_str(), pose.p_body_in_world.x(),
             pose.p_body_in_world.y());
  else
    ROS_WARN("%s: /initialpose refused: %s", name_.c_str(), e.c_str());
}

bool EstimatorNode::onGetState(toa_imu_localization::GetState::Request&,
                               toa_imu_localization::GetState::Response& res) {
  Vec6 bias = Vec6::Zero();
  res.initialized = seq_->initialized() && out_->lastOdometry(&res.odometry, &bias);
  for (int i = 0; i < 3; ++i) res.gyro_bias_radps[i] = bias[i], res.acc_bias_mps2[i] = bias[3 + i];
  res.message = res.initialized ? "the last odometry published" : "no estimate yet";
  return true;
}

void EstimatorNode::publishStatus(const StreamUpdate& u) {
  if (status_pub_.getNumSubscribers() == 0) return;
  pipeline::InputSequencer& seq = seq_->sequencer();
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
  SeqCounter imu_seq, toa_seq;
  size_t node_rejects = 0;
  double cb_max = 0.0;
  {
    std::lock_guard<std::mutex> l(stats_mu_);
    imu_seq = imu_seq_, toa_seq = toa_seq_, node_rejects = node_rejects_.total(), cb_max = imu_cb_max_ms_;
  }
  // Odometry latency over the last 1000 messages (5 s at 200 Hz), copied out so the IMU callback barely waits.
  std::vector<double> lat;
  double lat_max = 0.0;
  size_t lat_count = 0;
  {
    std::lock_guard<std::mutex> l(odom_mu_);
    const size_t n = odom_latency_ms_.size(), k = std::min<size_t>(n, 1000);
    lat.assign(odom_latency_ms_.end() - long(k), odom_latency_ms_.end());
    lat_max = odom_latency_max_ms_;
    lat_count = n;
  }
  kv("rejected_inputs", std::to_string(seq.rejectedTotal() + node_rejects));
  for (const auto& c : seq.rejected()) kv("rejected_" + c.first, std::to_string(c.second));
  kv("errors", std::to_string(seq.errors() + callback_errors_));
  kv("imu_messages", std::to_string(imu_seq.messages));
  kv("imu_dropped", std::to_string(imu_seq.gaps));
  kv("toa_dropped", std::to_string(toa_seq.gaps));
  kv("imu_held", std::to_string(seq.imuHeld()));
  kv("ranges_late", std::to_string(seq.lateRanges()));
  kv("imu_callback_max_ms", std::to_string(cb_max));
  kv("worker_queue_dropped", std::to_string(seq_->queueDropped()));
  kv("worker_queue_max", std::to_string(seq_->queueMax()));
  if (!lat.empty()) {
    std::sort(lat.begin(), lat.end());
    auto pct = [&](double q) { return eval::nearestRank(lat, q); };
    kv("odometry_latency_p50_ms", std::to_string(pct(0.50)));  // last 1000 messages
    kv("odometry_latency_p99_ms", std::to_string(pct(0.99)));  // last 1000 messages
    kv("odometry_latency_max_ms", std::to_string(lat_max));    // whole run
    kv("odometry_count", std::to_string(lat_count));
  }
  for (const auto& e : seq.estimator().diagnostics()) kv(e.first, std::to_string(e.second));
  d.status.push_back(st);
  // Integrity from the estimator's own innovations (estimation/integrity.h): OK / WARN (degraded) / ERROR (lost).
  if (!seq.integrity().empty()) {
    diagnostic_msgs::DiagnosticStatus is;
    is.name = name_ + ": integrity";
    is.hardware_id = "toa_imu_localization";
    const pipeline::IntegrityState s = seq.integrityState();
    is.level = s == pipeline::IntegrityState::kOk         ? diagnostic_msgs::DiagnosticStatus::OK
               : s == pipeline::IntegrityState::kDegraded ? diagnostic_msgs::DiagnosticStatus::WARN
                                                          : diagnostic_msgs::DiagnosticStatus::ERROR;
    is.message = pipeline::toString(s);
    auto ikv = [&](const std::string& k, const std::string& v) {
      diagnostic_msgs::KeyValue e;
      e.key = k;
      e.value = v;
      is.values.push_back(e);
    };
    ikv("state", pipeline::toString(s));
    ikv("statistic", std::to_string(seq.integrity().back().statistic));
    ikv("reason", seq.integrityReason());
    ikv("reinitialisations", std::to_string(seq.reinitialisations()));
    const auto ids = [](const std::vector<int>& v) {
      std::string out;
      for (const int id : v) out += (out.empty() ? "" : ",") + std::to_string(id);
      return out;
    };
    ikv("suspect_stations", ids(seq.suspectStations()));
    ikv("excluded_stations", ids(seq.excludedStations()));
    // A searched heading that the data has not (yet) determined (estimation/heading_search.h).
    const auto diag = seq.estimator().diagnostics();
    const auto hd = diag.find("heading_determined");
    if (hd != diag.end()) ikv("heading_determined", hd->second > 0.5 ? "true" : "false");
    d.status.push_back(is);
  }
  status_pub_.publish(d);
}

void EstimatorNode::checkHealth() {
  imu_watch_->check();
  toa_watch_->check();
  if (height_watch_) height_watch_->check();
  if (gt_watch_ && cfg_.seq.init.mode == "ground_truth" && !seq_->initialized()) gt_watch_->check();
  size_t imu_messages = 0;
  {
    std::lock_guard<std::mutex> l(stats_mu_);
    imu_messages = imu_seq_.messages;
  }
  if (cfg_.exit_when_idle_s > 0 && imu_messages > 0 && !finished_ &&
      (ros::WallTime::now() - last_imu_wall_).toSec() > cfg_.exit_when_idle_s) {
    ROS_INFO("%s: no IMU for %.1f s: finishing", name_.c_str(), cfg_.exit_when_idle_s);
    finish();
    ros::shutdown();
  }
}

namespace {
// The calling thread's scheduling: SCHED_FIFO at prio, or the normal policy (prio 0); 0 on success, else an errno.
int setThreadPriority(int prio) {
#ifdef __linux__
  sched_param sp{};
  sp.sched_priority = prio;
  return pthread_setschedparam(pthread_self(), prio > 0 ? SCHED_FIFO : SCHED_OTHER, &sp);
#else
  (void)prio;
  return ENOTSUP;
#endif
}
}  // namespace

void EstimatorNode::prepareCallbackPriority() {
  // A callback preempted by another process waits for the scheduler's next slice (milliseconds); a real-time
  // thread is not preempted by normal ones (docs/ros.md, "Real time"). The callbacks are short and event-driven.
  // Probed here and given back: the IMU callback takes it once the IMU is seen to arrive at real time.
  if (cfg_.callback_realtime_priority <= 0) return;
  const int e = setThreadPriority(cfg_.callback_realtime_priority);
  if (e == 0) {
    setThreadPriority(0);
    callback_priority_ = cfg_.callback_realtime_priority;
    ROS_INFO("%s: callbacks at real-time priority %d (SCHED_FIFO) while the IMU arrives at real time", name_.c_str(),
             callback_priority_);
  } else {
    ROS_WARN("%s: callback_realtime_priority %d not permitted (%s): the callbacks run at the normal priority (needs "
             "root, CAP_SYS_NICE or an rtprio limit, e.g. ulimit -r; 0 turns this off)",
             name_.c_str(), cfg_.callback_realtime_priority, std::strerror(e));
  }
}

void EstimatorNode::pacePriority() {
  imu_callbacks_rt_ += callback_rt_on_;
  if (callback_priority_ <= 0) return;
  // At a playback faster than real time the callbacks would take a CPU from the worker and the TOA source (at
  // 1000x, the generator's epochs then lag the IMU past what the input path can hold for): normal priority there.
  // The pace is the input path's (AsyncSequencer::imuAtRealTime).
  const bool want = seq_->imuAtRealTime();
  if (want != callback_rt_on_ && setThreadPriority(want ? callback_priority_ : 0) == 0) callback_rt_on_ = want;
}

// After seq_->finish() (the worker has ended).
pipeline::RunRecord EstimatorNode::record() const {
  // The sequencer's record (a filter has no smoothing: its own estimates are both trajectories) and the node's counts.
  const pipeline::InputSequencer& seq = seq_->sequencer();
  pipeline::RunRecord rec = seq.record();
  std::lock_guard<std::mutex> l1(stats_mu_), l2(odom_mu_);
  rec.odometry = odom_traj_;
  rec.odometry_latency_ms = odom_latency_ms_;
  rec.extra["worker_queue_dropped"] = double(seq_->queueDropped());
  rec.extra["ranges_lost_at_start"] = double(seq.rangesLostAtStart());
  rec.extra["worker_queue_max"] = double(seq_->queueMax());
  rec.extra["callback_realtime_priority"] = double(callback_priority_);
  rec.extra["callback_realtime_fraction"] =
      imu_seq_.messages ? double(imu_callbacks_rt_) / double(imu_seq_.messages) : 0.0;
  rec.extra["odometry_stale"] = double(seq_->odometry().stale());
  for (const auto& kv : node_rejects_.counts()) rec.rejected["node_" + kv.first] += kv.second;
  rec.extra["imu_messages"] = double(imu_seq_.messages);
  rec.extra["toa_messages"] = double(toa_seq_.messages);
  rec.extra["imu_dropped"] = double(imu_seq_.gaps);
  rec.extra["toa_dropped"] = double(toa_seq_.gaps);
  rec.extra["height_messages"] = double(height_seq_.messages);
  rec.extra["height_dropped"] = double(height_seq_.gaps);
  rec.extra["errors"] += double(callback_errors_);
  rec.extra["failed"] = (seq.failed() || callback_errors_ > 0) ? 1.0 : 0.0;
  rec.extra["exit_code"] = double(exit_code_);
  rec.extra["imu_callback_max_ms"] = imu_cb_max_ms_;
  rec.extra["imu_callback_mean_ms"] = imu_seq_.messages ? imu_cb_total_ms_ / double(imu_seq_.messages) : 0.0;
  rec.cpu_s = processCpuSeconds();
  rec.max_rss_kb = processMaxRssKb();
  return rec;
}

int EstimatorNode::finish() {
  std::lock_guard<std::mutex> fl(finish_mu_);
  if (finished_) return exit_code_;
  finished_ = true;
  if (op_spinner_) op_spinner_->stop();
  // The final refinement runs in this thread (the callbacks' when called from a timer): not at a real-time priority.
  if (callback_rt_on_ && setThreadPriority(0) == 0) callback_rt_on_ = false;
  try {
    seq_->finish();  // the worker drains its queue, then the sequencer's finish() (final refinement)
    out_->finish();
  } catch (const std::exception& e) {
    ++callback_errors_;
    ROS_ERROR("%s: finishing failed: %s (writing what there is)", name_.c_str(), e.what());
  }
  pipeline::InputSequencer& seq = seq_->sequencer();
  // A stop that is not the estimator giving up is a consumer's exception on the worker: a callback error.
  if (seq_->stopped() && !seq.failed()) ++callback_errors_;
  const size_t errors = seq.errors() + callback_errors_;
  exit_code_ = errors > 0 || seq.failed() ? 1 : 0;
  SeqCounter imu_seq, toa_seq, height_seq;
  double cb_max = 0.0;
  {
    std::lock_guard<std::mutex> l(stats_mu_);
    imu_seq = imu_seq_, toa_seq = toa_seq_, height_seq = height_seq_, cb_max = imu_cb_max_ms_;
  }
  // Input lost on the way (header sequence gaps: a queue that overflowed, a publisher that skipped): the estimate
  // is not the one of the recording, whatever its error. Counted in metrics.json (run.imu_dropped, toa_dropped,
  // height_dropped).
  if (imu_seq.gaps + toa_seq.gaps + height_seq.gaps > 0) {
    exit_code_ = 1;
    std::fprintf(stderr,
                 "%s: input lost: %zu IMU, %zu TOA and %zu downward-range messages dropped before the estimator (exit "
                 "code 1)\n",
                 name_.c_str(), imu_seq.gaps, toa_seq.gaps, height_seq.gaps);
  }
  // Input the worker's queue had no room for (run.worker_queue_dropped): lost as well.
  if (seq_->queueDropped() > 0) {
    exit_code_ = 1;
    std::fprintf(stderr, "%s: input lost: %zu inputs dropped at the estimator's full queue (exit code 1)\n",
                 name_.c_str(), seq_->queueDropped());
  }
  // Ranges that came after their node had left the smoother's window (a TOA source that fell that far behind a
  // fast playback): dropped by the estimator, lost as well (diagnostics late_too_old).
  {
    const auto d = seq.estimator().diagnostics();
    const auto it = d.find("late_too_old");
    if (it != d.end() && it->second > 0) {
      exit_code_ = 1;
      std::fprintf(stderr,
                   "%s: input lost: %.0f ranges came after their node had left the smoother's window (exit code 1)\n",
                   name_.c_str(), it->second);
    }
  }
  // Ranges of starts refused because their TOA came after the IMU since them had been dropped (a TOA source far
  // behind the playback): lost as well.
  if (seq.rangesLostAtStart() > 0) {
    exit_code_ = 1;
    std::fprintf(stderr,
                 "%s: input lost: %zu ranges of a start refused, their TOA too far behind the IMU (exit code 1)\n",
                 name_.c_str(), seq.rangesLostAtStart());
  }
  if (!seq.initialized()) {
    std::printf("%s: finished without initialising (IMU %zu, TOA %zu messages received)\n", name_.c_str(),
                imu_seq.messages, toa_seq.messages);
    std::fflush(stdout);
    return exit_code_;
  }
  const auto rec = record();
  const Json latency = pipeline::latencyJson(rec.odometry_latency_ms);  // null without odometry
  pipeline::RunSummary s;
  try {
    // The run's own counts are written under "run" (rec.extra); the odometry latency beside the keys of an
    // offline run.
    pipeline::ReportOptions ro;
    ro.write_groundtruth = true;
    ro.extra["odometry_latency_ms"] = latency;
    s = cfg_.output_dir.empty() ? pipeline::summarize(rec) : pipeline::writeRunReport(cfg_.output_dir, rec, ro);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: cannot write the outputs: %s\n", name_.c_str(), e.what());
    s = pipeline::summarize(rec);
    exit_code_ = 1;
  }
  const std::string heights = height_sub_ ? ", downward range " + std::to_string(height_seq.messages) + " msgs (" +
                                                 std::to_string(height_seq.gaps) + " dropped)"
                                           : std::string();
  std::printf("%s: %zu updates; IMU %zu msgs (%zu dropped), TOA %zu msgs (%zu dropped)%s, %zu rejected inputs, "
              "%zu resets, %zu errors%s\n",
              name_.c_str(), seq.updates(), imu_seq.messages, imu_seq.gaps, toa_seq.messages, toa_seq.gaps,
              heights.c_str(), seq.rejectedTotal(), seq.resets(), errors,
              seq.failed() ? " (the estimator gave up)" : "");
  if (errors > 0)
    std::printf("%s: last error: %s\n", name_.c_str(),
                seq.lastError().empty() ? seq_->stopReason().c_str() : seq.lastError().c_str());
  if (rec.update_ms.empty() && seq.updates() > 0)
    std::printf("%s: no history kept (keep_history false: bounded memory), so no update times or trajectories; "
                "IMU callback max %.3f ms\n", name_.c_str(), cb_max);
  else
    std::printf("%s: update time median %.3f ms, p95 %.3f ms, max %.3f ms; IMU callback max %.3f ms\n", name_.c_str(),
                s.timing_median_ms, s.timing_p95_ms, s.timing_max_ms, cb_max);
  if (!latency.is_null())
    std::printf("%s: odometry %zu msgs, latency p50 %.3f ms, p99 %.3f ms, max %.3f ms\n", name_.c_str(),
                latency["count"].get<size_t>(), latency["p50"].get<double>(), latency["p99"].get<double>(),
                latency["max"].get<double>());
  if (s.has_ate)
    std::printf("ATE smoothed %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\nATE online   %.4f m  (E_x %.4f  E_y %.4f  E_z %.4f)\n",
                s.ate_smoothed_m, s.rmse_xyz_smoothed_m.x(), s.rmse_xyz_smoothed_m.y(), s.rmse_xyz_smoothed_m.z(),
                s.ate_online_m, s.rmse_xyz_online_m.x(), s.rmse_xyz_online_m.y(), s.rmse_xyz_online_m.z());
  if (s.has_ate_odometry) std::printf("ATE odometry %.4f m  (IMU rate)\n", s.ate_odometry_m);
  if (!cfg_.output_dir.empty())
    std::printf("trajectories: %s/smoothed_tum.txt %s/online_tum.txt (metrics.json, timing.json, groundtruth_tum.txt%s)\n",
                cfg_.output_dir.c_str(), cfg_.output_dir.c_str(), rec.odometry.empty() ? "" : ", odometry_tum.txt");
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
  node->prepareCallbackPriority();  // after every other thread has started: they keep the normal priority
  ros::spin();
  // After Ctrl-C, roslaunch's shutdown, the idle exit or a failure: final refinement and the output files.
  const int rc = node->finish();
  // stderr, not rosconsole: ros::shutdown() has run.
  if (rc != 0) std::fprintf(stderr, "%s: exiting with code %d (a failure during the run; outputs written)\n", node_name, rc);
  return rc;
}

}  // namespace ros_layer
}  // namespace til
