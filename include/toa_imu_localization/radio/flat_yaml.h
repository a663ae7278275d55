/// @file flat_yaml.h
/// @brief A tiny reader for the flat `key: value` subset of YAML used by config/scenarios/*.yaml and
/// config/base_stations.yaml.
///
/// Why not yaml-cpp: the radio configs are flat on purpose (one scalar or one inline list `[a, b, c]` per key,
/// `#` comments), so a 100-line reader covers them, keeps the ROS-free core free of a new dependency, and lets the
/// loader report unknown keys (typos) itself. Nested maps, multi-line values and anchors are rejected with an error
/// naming the file and line.
#pragma once

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace til::radio {

/// Error from the config readers/validators; what() lists every problem found.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The key/value pairs of one flat YAML file, with typed accessors that record problems instead of throwing.
class FlatYaml {
 public:
  /// Parse `path`; throws ConfigError on unreadable files or lines outside the supported subset.
  static FlatYaml load(const std::string& path);
  /// Parse YAML text (name is used in messages).
  static FlatYaml parse(const std::string& text, const std::string& name);

  bool has(const std::string& key) const { return values_.count(key) > 0; }
  /// Read a number into `out` if the key exists (marks it used); records a problem if it is not a number.
  void get(const std::string& key, double& out);
  void get(const std::string& key, int& out);
  void get(const std::string& key, bool& out);
  void get(const std::string& key, std::string& out);
  /// Read an inline list of numbers `[a, b, c]`.
  void get(const std::string& key, std::vector<double>& out);
  /// Keys present in the file but never read: reported as "unknown key" problems by the loaders.
  std::vector<std::string> unusedKeys() const;
  /// Problems found while reading values ("file: key 'x': not a number: 'abc'").
  const std::vector<std::string>& problems() const { return problems_; }
  const std::string& name() const { return name_; }

 private:
  std::string name_;
  std::map<std::string, std::string> values_;
  std::map<std::string, int> lines_;
  std::map<std::string, bool> used_;
  std::vector<std::string> problems_;
  void problem(const std::string& key, const std::string& what);
};

}  // namespace til::radio
