#include "toa_imu_localization/ros/reconfigure.h"

#include <dynamic_reconfigure/server.h>

#include <boost/thread/recursive_mutex.hpp>
#include <sstream>

#include "toa_imu_localization/EstimatorConfig.h"
#include "toa_imu_localization/ros/estimator_node.h"

namespace til {
namespace ros_layer {

namespace {

// The estimator's fields are reached through its parameter table (pipeline::EstimatorParams::table()), so that a
// key has the name, type and field of the YAML parameter.
template <class T>
T* field(ParamTable& t, const std::string& key) {
  return std::get<T*>(t.fields().at(key));
}

// The node-level runtime key (path_rate_hz) is checked as EstimatorNodeConfig::read() checks it.
void nodeProblems(const EstimatorNodeConfig& c, std::vector<std::string>* p) {
  if (!(c.path_rate_hz > 0) || !std::isfinite(c.path_rate_hz)) p->push_back("path_rate_hz: must be > 0 and finite");
}

}  // namespace

const std::vector<std::string>& runtimeParamKeys() {
  static const std::vector<std::string> keys = {"range_robust_kernel", "range_robust_threshold", "range_gate_sigmas",
                                                "relinearize_threshold", "path_rate_hz"};
  return keys;
}

void copyRuntimeParams(const EstimatorNodeConfig& from, EstimatorNodeConfig* to) {
  pipeline::EstimatorParams src = from.est.graph;  // table() needs a mutable struct
  ParamTable a = src.table(), b = to->est.graph.table();
  *field<std::string>(b, "range_robust_kernel") = *field<std::string>(a, "range_robust_kernel");
  for (const char* k : {"range_robust_threshold", "range_gate_sigmas", "relinearize_threshold"})
    *field<double>(b, k) = *field<double>(a, k);
  to->path_rate_hz = from.path_rate_hz;
}

std::vector<std::string> runtimeParamProblems(const EstimatorNodeConfig& c) {
  std::vector<std::string> p = c.est.graph.validate();
  nodeProblems(c, &p);
  return p;
}

struct Reconfigure::Impl {
  EstimatorNode& node;
  boost::recursive_mutex mutex;  // the server's own (the config it publishes)
  dynamic_reconfigure::Server<toa_imu_localization::EstimatorConfig> server;

  Impl(EstimatorNode& n, const ros::NodeHandle& pnh) : node(n), server(mutex, pnh) {}

  static void toConfig(const EstimatorNodeConfig& c, toa_imu_localization::EstimatorConfig* out) {
    out->range_robust_kernel = c.est.graph.range_robust_kernel;
    out->range_robust_threshold = c.est.graph.range_robust_threshold;
    out->range_gate_sigmas = c.est.graph.range_gate_sigmas;
    out->relinearize_threshold = c.est.graph.smoother.relinearize_threshold;
    out->path_rate_hz = c.path_rate_hz;
  }

  void onSet(toa_imu_localization::EstimatorConfig& req, uint32_t) {
    const EstimatorNodeConfig& now = node.config();
    EstimatorNodeConfig next = now;
    ParamTable t = next.est.graph.table();
    *field<std::string>(t, "range_robust_kernel") = req.range_robust_kernel;
    *field<double>(t, "range_robust_threshold") = req.range_robust_threshold;
    *field<double>(t, "range_gate_sigmas") = req.range_gate_sigmas;
    *field<double>(t, "relinearize_threshold") = req.relinearize_threshold;
    next.path_rate_hz = req.path_rate_hz;
    const auto problems = runtimeParamProblems(next);
    if (!problems.empty()) {
      std::ostringstream s;
      for (const auto& p : problems) s << "\n  - " << p;
      ROS_ERROR("%s: reconfiguration refused, nothing changed:%s", ros::this_node::getName().c_str(), s.str().c_str());
      toConfig(now, &req);  // the server publishes (and answers with) the values in force
      return;
    }
    const bool changed = next.est.graph.range_robust_kernel != now.est.graph.range_robust_kernel ||
                         next.est.graph.range_robust_threshold != now.est.graph.range_robust_threshold ||
                         next.est.graph.range_gate_sigmas != now.est.graph.range_gate_sigmas ||
                         next.est.graph.smoother.relinearize_threshold != now.est.graph.smoother.relinearize_threshold ||
                         next.path_rate_hz != now.path_rate_hz;
    if (!changed) return;  // e.g. the server's first call, with the values in force
    const std::string failed = node.applyParams(next);
    if (!failed.empty()) {
      ROS_ERROR("%s: reconfiguration not applied: %s", ros::this_node::getName().c_str(), failed.c_str());
      toConfig(now, &req);
      return;
    }
    ROS_INFO("%s: reconfigured: range_robust_kernel %s, range_robust_threshold %g, range_gate_sigmas %g, "
             "relinearize_threshold %g, path_rate_hz %g",
             ros::this_node::getName().c_str(), req.range_robust_kernel.c_str(), req.range_robust_threshold,
             req.range_gate_sigmas, req.relinearize_threshold, req.path_rate_hz);
  }
};

Reconfigure::Reconfigure(EstimatorNode& node, const ros::NodeHandle& pnh) : impl_(std::make_unique<Impl>(node, pnh)) {
  // Start from the node's parameters (already validated at startup), not from the generator's defaults.
  toa_imu_localization::EstimatorConfig c;
  Impl::toConfig(node.config(), &c);
  impl_->server.updateConfig(c);
  impl_->server.setCallback([this](toa_imu_localization::EstimatorConfig& r, uint32_t level) { impl_->onSet(r, level); });
}

Reconfigure::~Reconfigure() = default;

std::unique_ptr<Reconfigure> startReconfigure(EstimatorNode& node, const ros::NodeHandle& pnh) {
  if (node.config().estimator != "graph") return nullptr;
  return std::make_unique<Reconfigure>(node, pnh);
}

}  // namespace ros_layer
}  // namespace til
