// Strict YAML mapping reader on yaml-cpp: see yaml_fields.h.
#include "toa_imu_localization/common/yaml_fields.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>

namespace til {
namespace {

// A YAML number as strtod reads it, plus YAML's .nan / .inf spellings (validators then reject them by name).
bool parseDouble(const std::string& t, double& out) {
  if (t.empty()) return false;
  if (t == ".nan" || t == ".NaN" || t == ".NAN" || t == "nan" || t == "NaN") {
    out = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  if (t == ".inf" || t == ".Inf" || t == "+.inf" || t == "-.inf" || t == "-.Inf" || t == "+.Inf") {
    out = (t[0] == '-' ? -1.0 : 1.0) * std::numeric_limits<double>::infinity();
    return true;
  }
  char* end = nullptr;
  errno = 0;
  out = std::strtod(t.c_str(), &end);
  return errno == 0 && end && *end == '\0';
}

}  // namespace

YAML::Node loadYamlFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError("cannot read config file '" + path + "'");
  return loadYaml(in, path);
}

YAML::Node loadYaml(std::istream& in, const std::string& name) {
  try {
    return YAML::Load(in);
  } catch (const YAML::Exception& e) {
    throw ConfigError(name + ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1) +
                      ": not valid YAML: " + e.msg);
  }
}

void throwIfProblems(const std::string& what, const std::vector<std::string>& problems) {
  if (problems.empty()) return;
  std::string msg = what + ":";
  for (const auto& p : problems) msg += "\n  " + p;
  throw ConfigError(msg);
}

YamlFields::YamlFields(const YAML::Node& map, std::string file, std::string where)
    : map_(map), file_(std::move(file)), where_(std::move(where)) {
  if (!map_.IsMap()) {
    problem(map_.IsNull() ? "is empty (expected 'key: value' entries)" : "expected a mapping of 'key: value' entries");
    return;
  }
  for (const auto& kv : map_) {
    const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : std::string("?");
    const int line = kv.first.Mark().line + 1;
    if (index(key) >= 0) {
      problems_.push_back(at(line) + "duplicate key '" + key + "'");
      continue;
    }
    keys_.push_back(key);
    values_.push_back(kv.second);  // kept: a lookup by key in the YAML map converts every key again
    used_.push_back(false);
    lines_.push_back(line);
  }
}

int YamlFields::index(const std::string& key) const {
  for (size_t i = 0; i < keys_.size(); ++i)
    if (keys_[i] == key) return int(i);
  return -1;
}

std::string YamlFields::at(int line) const {
  std::string s = file_ + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": ";
  if (!where_.empty()) s += where_ + ": ";
  return s;
}

std::string YamlFields::location() const {
  std::string s = at(map_.Mark().line + 1);
  return s.substr(0, s.size() - 2);
}

std::string YamlFields::raw(const YAML::Node& n) const {
  if (n.IsScalar()) return n.Scalar();
  if (n.IsSequence()) return "a list";
  if (n.IsMap()) return "a mapping";
  return "nothing";
}

bool YamlFields::has(const std::string& key) const { return index(key) >= 0; }

YAML::Node YamlFields::node(const std::string& key) {
  const int i = index(key);
  if (i < 0) return YAML::Node();
  used_[i] = true;
  return values_[i];
}

void YamlFields::problem(const std::string& key, const std::string& what) {
  const int i = index(key);
  problems_.push_back(at(i >= 0 ? lines_[i] : map_.Mark().line + 1) + "key '" + key + "': " + what);
}

void YamlFields::problem(const std::string& what) { problems_.push_back(at(map_.Mark().line + 1) + what); }

void YamlFields::get(const std::string& key, double& out) {
  if (!has(key)) return;
  const YAML::Node n = node(key);
  double v;
  if (!n.IsScalar() || !parseDouble(n.Scalar(), v)) return problem(key, "not a number: '" + raw(n) + "'");
  out = v;
}

void YamlFields::get(const std::string& key, int& out) {
  if (!has(key)) return;
  const YAML::Node n = node(key);
  double v;
  if (!n.IsScalar() || !parseDouble(n.Scalar(), v)) return problem(key, "not a number: '" + raw(n) + "'");
  if (!(v == std::floor(v)) || std::abs(v) > 2e9) return problem(key, "not an integer: '" + raw(n) + "'");
  out = static_cast<int>(v);
}

void YamlFields::get(const std::string& key, bool& out) {
  if (!has(key)) return;
  const YAML::Node n = node(key);
  const std::string v = n.IsScalar() ? n.Scalar() : raw(n);
  if (v == "true" || v == "True") out = true;
  else if (v == "false" || v == "False") out = false;
  else problem(key, "not a boolean (true/false): '" + v + "'");
}

void YamlFields::get(const std::string& key, std::string& out) {
  if (!has(key)) return;
  const YAML::Node n = node(key);
  if (!n.IsScalar()) return problem(key, "expected a single value, got " + raw(n));
  out = n.Scalar();
}

void YamlFields::get(const std::string& key, std::vector<double>& out) {
  if (!has(key)) return;
  const YAML::Node n = node(key);
  if (!n.IsSequence()) return problem(key, "expected a list '[a, b, ...]', got '" + raw(n) + "'");
  std::vector<double> items;
  for (const auto& item : n) {
    double d;
    if (!item.IsScalar() || !parseDouble(item.Scalar(), d))
      return problem(key, "list item is not a number: '" + raw(item) + "'");
    items.push_back(d);
  }
  out = items;
}

std::vector<std::string> YamlFields::problems() const {
  std::vector<std::string> out = problems_;
  for (size_t i = 0; i < keys_.size(); ++i)
    if (!used_[i]) out.push_back(at(lines_[i]) + "unknown key '" + keys_[i] + "'");
  return out;
}

}  // namespace til
