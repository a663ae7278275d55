/// @file yaml_fields.h
/// @brief Strict reading of YAML mappings with yaml-cpp, for every YAML file of the core (scenario files, the
///        deployment file): typed getters that collect problems instead of throwing, duplicate and unknown keys
///        reported, every message prefixed with "FILE:LINE: ..." so that the user can find the entry.
#pragma once

#include <istream>
#include <stdexcept>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace til {

/// Error from a config loader; what() lists every problem found, one per line.
class ConfigError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Parse a YAML file; throws ConfigError naming the file (and line and column on a syntax error).
YAML::Node loadYamlFile(const std::string& path);
/// The same on YAML text in a stream; name stands for it in the errors.
YAML::Node loadYaml(std::istream& in, const std::string& name);

/// Throw ConfigError("what:\n  p1\n  p2...") if problems is non-empty.
void throwIfProblems(const std::string& what, const std::vector<std::string>& problems);

/// The keys of one YAML mapping, read one by one. Each getter does nothing when the key is absent, marks the key
/// as read and records a problem (instead of throwing) when the value has the wrong type.
class YamlFields {
 public:
  /// `where` prefixes every message, e.g. "config/base_stations.yaml" or "deployment.yaml: base station #2";
  /// `file` is the file name used with line numbers. A node that is not a mapping is recorded as a problem.
  YamlFields(const YAML::Node& map, std::string file, std::string where = "");

  bool has(const std::string& key) const;
  void get(const std::string& key, double& out);
  void get(const std::string& key, int& out);
  void get(const std::string& key, bool& out);
  void get(const std::string& key, std::string& out);
  /// A sequence of numbers, e.g. [x, y, z].
  void get(const std::string& key, std::vector<double>& out);
  /// The raw node of a key (marks it read); a null node if absent.
  YAML::Node node(const std::string& key);

  /// Record a problem about a key ("FILE:LINE: where: key 'k': what").
  void problem(const std::string& key, const std::string& what);
  /// Record a problem about the mapping itself ("FILE:LINE: where: what").
  void problem(const std::string& what);
  /// "FILE:LINE: where" of the mapping (the prefix of its messages).
  std::string location() const;
  /// Problems found so far, plus one "unknown key 'k'" per key that was never read.
  std::vector<std::string> problems() const;

 private:
  YAML::Node map_;
  std::string file_, where_;
  std::vector<std::string> keys_;
  std::vector<YAML::Node> values_;  ///< the value of keys_[i]
  std::vector<bool> used_;
  std::vector<int> lines_;
  std::vector<std::string> problems_;
  int index(const std::string& key) const;
  std::string at(int line) const;
  std::string raw(const YAML::Node& n) const;
};

}  // namespace til
