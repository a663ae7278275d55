// Tiny flat-YAML reader: see flat_yaml.h for the supported subset and why.
#include "toa_imu_localization/radio/flat_yaml.h"

#include <cerrno>
#include <cmath>
#include <limits>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace til::radio {
namespace {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

// Strip a trailing comment that is not inside quotes.
std::string stripComment(const std::string& s) {
  bool quoted = false;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '"' || s[i] == '\'') quoted = !quoted;
    if (s[i] == '#' && !quoted && (i == 0 || s[i - 1] == ' ' || s[i - 1] == '\t')) return s.substr(0, i);
  }
  return s;
}

bool parseDouble(const std::string& s, double& out) {
  const std::string t = trim(s);
  if (t.empty()) return false;
  if (t == ".nan" || t == ".NaN" || t == "nan" || t == "NaN") {
    out = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  char* end = nullptr;
  errno = 0;
  out = std::strtod(t.c_str(), &end);
  return errno == 0 && end && *end == '\0';
}

}  // namespace

FlatYaml FlatYaml::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError("cannot read config file '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse(ss.str(), path);
}

FlatYaml FlatYaml::parse(const std::string& text, const std::string& name) {
  FlatYaml y;
  y.name_ = name;
  std::istringstream in(text);
  std::string line;
  int n = 0;
  std::vector<std::string> bad;
  while (std::getline(in, line)) {
    ++n;
    const std::string body = trim(stripComment(line));
    if (body.empty() || body == "---") continue;
    if (line.find_first_not_of(" \t") != 0) {
      bad.push_back(name + ":" + std::to_string(n) + ": indented (nested) keys are not supported: '" + body + "'");
      continue;
    }
    const auto colon = body.find(':');
    if (colon == std::string::npos || colon == 0) {
      bad.push_back(name + ":" + std::to_string(n) + ": expected 'key: value', got '" + body + "'");
      continue;
    }
    const std::string key = trim(body.substr(0, colon));
    std::string value = trim(body.substr(colon + 1));
    if (value.empty()) {
      bad.push_back(name + ":" + std::to_string(n) + ": key '" + key + "' has no value (nested maps are not supported)");
      continue;
    }
    if (value.size() >= 2 && (value.front() == '"' || value.front() == '\'') && value.back() == value.front())
      value = value.substr(1, value.size() - 2);
    if (y.values_.count(key)) {
      bad.push_back(name + ":" + std::to_string(n) + ": duplicate key '" + key + "'");
      continue;
    }
    y.values_[key] = value;
    y.lines_[key] = n;
  }
  if (!bad.empty()) {
    std::string msg = "invalid config file:";
    for (const auto& b : bad) msg += "\n  " + b;
    throw ConfigError(msg);
  }
  return y;
}

void FlatYaml::problem(const std::string& key, const std::string& what) {
  problems_.push_back(name_ + ":" + std::to_string(lines_[key]) + ": key '" + key + "': " + what);
}

void FlatYaml::get(const std::string& key, double& out) {
  if (!has(key)) return;
  used_[key] = true;
  double v;
  if (!parseDouble(values_[key], v)) return problem(key, "not a number: '" + values_[key] + "'");
  out = v;
}

void FlatYaml::get(const std::string& key, int& out) {
  if (!has(key)) return;
  double v;
  const size_t before = problems_.size();
  get(key, v);
  if (problems_.size() != before) return;
  if (!(v == std::floor(v)) || std::abs(v) > 2e9) return problem(key, "not an integer: '" + values_[key] + "'");
  out = static_cast<int>(v);
}

void FlatYaml::get(const std::string& key, bool& out) {
  if (!has(key)) return;
  used_[key] = true;
  const std::string& v = values_[key];
  if (v == "true" || v == "True") out = true;
  else if (v == "false" || v == "False") out = false;
  else problem(key, "not a boolean (true/false): '" + v + "'");
}

void FlatYaml::get(const std::string& key, std::string& out) {
  if (!has(key)) return;
  used_[key] = true;
  out = values_[key];
}

void FlatYaml::get(const std::string& key, std::vector<double>& out) {
  if (!has(key)) return;
  used_[key] = true;
  const std::string v = values_[key];
  if (v.size() < 2 || v.front() != '[' || v.back() != ']')
    return problem(key, "expected an inline list '[a, b, ...]', got '" + v + "'");
  std::vector<double> items;
  std::stringstream ss(v.substr(1, v.size() - 2));
  std::string item;
  while (std::getline(ss, item, ',')) {
    double d;
    if (!parseDouble(item, d)) return problem(key, "list item is not a number: '" + trim(item) + "'");
    items.push_back(d);
  }
  out = items;
}

std::vector<std::string> FlatYaml::unusedKeys() const {
  std::vector<std::string> out;
  for (const auto& kv : values_)
    if (!used_.count(kv.first)) out.push_back(name_ + ":" + std::to_string(lines_.at(kv.first)) + ": unknown key '" + kv.first + "'");
  return out;
}

}  // namespace til::radio
