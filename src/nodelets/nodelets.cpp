// The estimator and the TOA generator as nodelets: the same classes as estimator_node and toa_generator_node
// (ros_layer::EstimatorNode, ros_layer::ToaGeneratorRos), so that both can share one process and pass /toa without
// the network (launch/euroc_nodelets.launch). Callbacks run on each nodelet's single-threaded queue, as in a node.
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>  // Debian: the ROS 2 pluginlib, which reads ROS 1 package.xml exports too

#include <cstdio>
#include <memory>
#include <stdexcept>

#include "toa_imu_localization/ros/estimator_node.h"
#include "toa_imu_localization/ros/reconfigure.h"
#include "toa_imu_localization/ros/toa_generator_ros.h"

namespace til {
namespace ros_layer {

/// estimator_node as a nodelet (graph estimator). Bad parameters fail the load (the manager reports them); the
/// outputs are written when the nodelet is unloaded or the manager shuts down, or at the idle exit
/// (exit_when_idle_s, which shuts the manager down as it ends estimator_node).
class EstimatorNodelet : public nodelet::Nodelet {
 public:
  ~EstimatorNodelet() override {
    reconfigure_.reset();
    if (node_ && node_->finish() != 0)
      std::fprintf(stderr, "%s: a failure during the run (outputs written; run.exit_code in metrics.json)\n",
                   getName().c_str());
  }

 private:
  void onInit() override {
    try {
      node_ = std::make_unique<EstimatorNode>(getNodeHandle(), getPrivateNodeHandle(), "graph");
    } catch (const std::exception& e) {
      NODELET_FATAL("%s cannot start: %s", getName().c_str(), e.what());
      throw std::runtime_error(getName() + " cannot start (parameters)");
    }
    reconfigure_ = startReconfigure(*node_, getPrivateNodeHandle());
  }
  std::unique_ptr<EstimatorNode> node_;
  std::unique_ptr<Reconfigure> reconfigure_;
};

/// toa_generator_node as a nodelet.
class ToaGeneratorNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    try {
      gen_ = std::make_unique<ToaGeneratorRos>(getNodeHandle(), getPrivateNodeHandle());
    } catch (const std::exception& e) {
      NODELET_FATAL("%s cannot start: %s", getName().c_str(), e.what());
      throw std::runtime_error(getName() + " cannot start (parameters)");
    }
  }
  std::unique_ptr<ToaGeneratorRos> gen_;
};

}  // namespace ros_layer
}  // namespace til

PLUGINLIB_EXPORT_CLASS(til::ros_layer::EstimatorNodelet, nodelet::Nodelet)
PLUGINLIB_EXPORT_CLASS(til::ros_layer::ToaGeneratorNodelet, nodelet::Nodelet)
