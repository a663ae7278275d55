/// @file param_reader.h
/// @brief Reads a node's private parameters into plain structs, collecting every problem (wrong type, bad value,
///        unknown key) instead of stopping at the first, so that a node can refuse to start with one clear list.
#pragma once

#include <ros/node_handle.h>

#include <set>
#include <string>
#include <vector>

#include "toa_imu_localization/common/param_table.h"

namespace til {
namespace ros_layer {

class ParamReader {
 public:
  explicit ParamReader(const ros::NodeHandle& nh) : nh_(nh) {}

  /// Each get*() leaves *out untouched when the key is absent; a present key of the wrong type is a problem.
  void get(const std::string& key, double* out);  ///< accepts int or double
  void get(const std::string& key, int* out);
  void get(const std::string& key, bool* out);
  void get(const std::string& key, std::string* out);
  void get(const std::string& key, std::vector<double>* out);  ///< list of numbers
  void get(const std::string& key, std::vector<int>* out);     ///< list of ints
  /// A numeric list of exactly n values (n > 0).
  void getFixed(const std::string& key, std::vector<double>* out, size_t n);

  /// Every field of a parameter table, each by its type (a Vec3 as a list of 3 numbers, an unsigned as an int >= 0).
  void read(const ParamTable& t);

  void problem(const std::string& p) { problems_.push_back(p); }
  /// Whether the key is set (a default that depends on other keys applies only when it is not).
  bool has(const std::string& key) const { return nh_.hasParam(key); }
  /// Adds "unknown parameter" for every key under the node's namespace that no get*() asked for.
  void checkUnknown();
  const std::vector<std::string>& problems() const { return problems_; }
  /// Every problem, one per line, prefixed with the namespace.
  std::string report() const;

 private:
  bool fetch(const std::string& key, XmlRpc::XmlRpcValue* v);
  ros::NodeHandle nh_;
  std::set<std::string> asked_;
  std::vector<std::string> problems_;
};

}  // namespace ros_layer
}  // namespace til
