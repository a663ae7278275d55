/// @file reconfigure.h
/// @brief Runtime reconfiguration of estimator_node (dynamic_reconfigure, cfg/Estimator.cfg): the range robust
///        kernel and its threshold, the innovation gate, the smoother's relinearisation threshold and the path
///        publication rate. Every new set is checked as the YAML parameters are (EstimatorParams::validate() and the
///        node's own checks); a set with a bad value is refused as a whole, with every bad field named, and the
///        estimator is left untouched. A valid set goes to EstimatorNode::applyParams() in one call.
#pragma once

#include <ros/node_handle.h>

#include <memory>
#include <string>
#include <vector>

#include "toa_imu_localization/ros/node_config.h"

namespace til {
namespace ros_layer {

class EstimatorNode;

/// The runtime-reconfigurable keys (those of cfg/Estimator.cfg).
const std::vector<std::string>& runtimeParamKeys();
/// Copies the runtime-reconfigurable fields of from into to (nothing else).
void copyRuntimeParams(const EstimatorNodeConfig& from, EstimatorNodeConfig* to);
/// Every problem of c's runtime-reconfigurable fields, each naming its field (empty: valid).
std::vector<std::string> runtimeParamProblems(const EstimatorNodeConfig& c);

/// The dynamic_reconfigure server of one EstimatorNode, under its private namespace (~set_parameters,
/// ~parameter_descriptions, ~parameter_updates). Destroy it before the node.
class Reconfigure {
 public:
  Reconfigure(EstimatorNode& node, const ros::NodeHandle& pnh);
  ~Reconfigure();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A server for the graph estimator; nullptr for the filters (pf, eskf), which have none of these parameters.
std::unique_ptr<Reconfigure> startReconfigure(EstimatorNode& node, const ros::NodeHandle& pnh);

}  // namespace ros_layer
}  // namespace til
