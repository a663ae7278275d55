// The deployment file loader: see deployment.h.
#include "toa_imu_localization/common/deployment.h"

#include <algorithm>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>

namespace til {

std::vector<std::string> stationProblems(const std::vector<StationConfig>& stations, int comb_size,
                                         const std::function<std::string(size_t)>& name) {
  std::vector<std::string> p;
  std::set<int> ids;
  std::set<std::pair<int, int>> identities;
  for (size_t i = 0; i < stations.size(); ++i) {
    const StationConfig& b = stations[i];
    const std::string n = name(i);
    if (b.bs.id < 1) p.push_back(n + "id = " + std::to_string(b.bs.id) + ": must be >= 1");
    if (!ids.insert(b.bs.id).second) p.push_back(n + "duplicate bs id " + std::to_string(b.bs.id));
    if (b.prs_id < 0 || b.prs_id > kMaxPrsId)
      p.push_back(n + "prs_id = " + std::to_string(b.prs_id) + ": must be in 0.." + std::to_string(kMaxPrsId));
    if (b.comb_offset < 0 || b.comb_offset >= comb_size)
      p.push_back(n + "comb_offset = " + std::to_string(b.comb_offset) + ": must be in 0.." +
                  std::to_string(comb_size - 1));
    if (!identities.insert({b.prs_id, b.comb_offset}).second)
      p.push_back(n + "prs_id/comb_offset pair (" + std::to_string(b.prs_id) + ", " + std::to_string(b.comb_offset) +
                  ") is used by another BS: the BSs would not be separable");
    if (!b.bs.p_in_world.allFinite()) p.push_back(n + "position is not finite");
    if (b.position_sigma_m && !(*b.position_sigma_m > 0.0 && std::isfinite(*b.position_sigma_m)))
      p.push_back(n + "position_sigma_m = " + std::to_string(*b.position_sigma_m) + ": must be positive and finite");
    if (b.clock_offset_ns && !std::isfinite(*b.clock_offset_ns)) p.push_back(n + "clock_offset_ns is not finite");
    if (b.range_bias_m && !std::isfinite(*b.range_bias_m)) p.push_back(n + "range_bias_m is not finite");
    if (b.tx_power_dbm && !(*b.tx_power_dbm >= 0.0 && *b.tx_power_dbm <= 60.0))
      p.push_back(n + "tx_power_dbm = " + std::to_string(*b.tx_power_dbm) + ": must be in [0, 60] dBm");
    if (b.antenna_gain_dbi && !(std::abs(*b.antenna_gain_dbi) <= 40.0))
      p.push_back(n + "antenna_gain_dbi = " + std::to_string(*b.antenna_gain_dbi) + ": must be in [-40, 40] dBi");
  }
  return p;
}

namespace {
std::vector<StationConfig> deploymentOf(const YAML::Node& root, const std::string& path);
}  // namespace

std::vector<StationConfig> loadDeployment(const std::string& path) { return deploymentOf(loadYamlFile(path), path); }

std::vector<StationConfig> loadDeployment(std::istream& in, const std::string& name) {
  return deploymentOf(loadYaml(in, name), name);
}

namespace {
std::vector<StationConfig> deploymentOf(const YAML::Node& root, const std::string& path) {
  YamlFields top(root, path);
  std::vector<std::string> problems;
  const YAML::Node list = top.node("base_stations");
  std::vector<StationConfig> out;
  std::vector<std::string> names;
  bool entries_ok = true;
  if (root.IsMap() && !top.has("base_stations")) top.problem("missing key 'base_stations' (a list of stations)");
  else if (root.IsMap() && (!list.IsSequence() || list.size() == 0))
    top.problem("base_stations", "expected a non-empty list of stations '- {id: 1, position_m: [x, y, z], ...}'");
  else if (list.IsSequence()) {
    for (size_t i = 0; i < list.size(); ++i) {
      // Entry name: its 1-based place in the list, and its id when it has a readable one.
      std::string where = "base station #" + std::to_string(i + 1);
      if (list[i].IsMap() && list[i]["id"] && list[i]["id"].IsScalar()) where += " (id " + list[i]["id"].Scalar() + ")";
      YamlFields e(list[i], path, where);
      StationConfig s;
      for (const char* key : {"id", "position_m", "prs_id", "comb_offset"})
        if (list[i].IsMap() && !e.has(key)) e.problem(std::string("missing key '") + key + "'");
      e.get("id", s.bs.id);
      std::vector<double> pos;
      e.get("position_m", pos);
      const YAML::Node pn = list[i].IsMap() ? list[i]["position_m"] : YAML::Node();
      if (pn.IsSequence() && pn.size() != 3)
        e.problem("position_m", "must have 3 numbers [x, y, z] in metres, got " + std::to_string(pn.size()));
      else if (pos.size() == 3) s.bs.p_in_world = Vec3(pos[0], pos[1], pos[2]);
      e.get("prs_id", s.prs_id);
      e.get("comb_offset", s.comb_offset);
      // The optional numbers: absent stays absent (std::nullopt), present is read and checked like the others.
      auto optional = [&](const char* key, std::optional<double>* out) {
        if (!e.has(key)) return;
        double v = 0.0;
        e.get(key, v);
        *out = v;
      };
      optional("position_sigma_m", &s.position_sigma_m);
      optional("clock_offset_ns", &s.clock_offset_ns);
      optional("range_bias_m", &s.range_bias_m);
      optional("tx_power_dbm", &s.tx_power_dbm);
      optional("antenna_gain_dbi", &s.antenna_gain_dbi);
      const auto ep = e.problems();
      entries_ok = entries_ok && ep.empty();
      problems.insert(problems.end(), ep.begin(), ep.end());
      out.push_back(s);
      names.push_back(e.location() + ": ");
    }
  }
  // Value checks once every entry could be read (a missing field would otherwise also count as a duplicate).
  if (entries_ok)
    for (const auto& s : stationProblems(out, kMaxPrsCombSize, [&](size_t i) { return names[i]; }))
      problems.push_back(s);
  const auto tp = top.problems();
  problems.insert(problems.begin(), tp.begin(), tp.end());
  throwIfProblems("invalid deployment file " + path, problems);
  return out;
}
}  // namespace

std::vector<StationConfig> firstStations(const std::vector<StationConfig>& all, int k, const std::string& source) {
  if (k < 0 || k > int(all.size()))
    throw ConfigError(std::to_string(k) + " is not in 1.." + std::to_string(all.size()) + " (" + source + " has " +
                      std::to_string(all.size()) + " base stations; 0 means all of them)");
  return std::vector<StationConfig>(all.begin(), all.begin() + (k == 0 ? all.size() : size_t(k)));
}

std::vector<StationConfig> stationsWithIds(const std::vector<StationConfig>& all, const std::vector<int>& ids,
                                           const std::string& source) {
  std::vector<StationConfig> out;
  std::vector<std::string> problems;
  std::set<int> seen;
  for (int id : ids) {
    const auto it = std::find_if(all.begin(), all.end(), [id](const StationConfig& s) { return s.bs.id == id; });
    if (it == all.end()) problems.push_back("no base station with id " + std::to_string(id) + " in " + source);
    else out.push_back(*it);
    if (!seen.insert(id).second) problems.push_back("id " + std::to_string(id) + " appears twice");
  }
  if (ids.empty()) problems.push_back("no station id given");
  if (!problems.empty()) {
    std::string msg = problems.front();
    for (size_t i = 1; i < problems.size(); ++i) msg += "; " + problems[i];
    throw ConfigError(msg);
  }
  return out;
}

std::vector<StationConfig> loadStations(const std::string& path, int k) {
  const auto all = loadDeployment(path);
  try {
    return firstStations(all, k, path);
  } catch (const ConfigError& e) {
    throw ConfigError(std::string("--num-bs ") + e.what());
  }
}

std::vector<BaseStation> positionsOf(const std::vector<StationConfig>& stations) {
  std::vector<BaseStation> out;
  for (const auto& s : stations) out.push_back(s.bs);
  return out;
}

std::map<int, double> rangeBiasesOf(const std::vector<StationConfig>& stations) {
  std::map<int, double> out;
  for (const auto& s : stations)
    if (s.range_bias_m) out[s.bs.id] = *s.range_bias_m;
  return out;
}

bool removeRangeBias(const std::map<int, double>& bias_by_id, RangeMeasurement* r) {
  if (r->type != MeasurementType::kToa || bias_by_id.empty()) return false;
  const auto it = bias_by_id.find(r->bs_id);
  if (it == bias_by_id.end()) return false;
  r->range_m -= it->second;
  return true;
}

void writeDeployment(const std::string& path, const std::vector<StationConfig>& stations,
                     const std::vector<std::string>& comment) {
  std::ofstream f(path, std::ios::trunc);
  if (!f) throw ConfigError(path + ": cannot open for writing");
  auto num = [](double v) {
    char b[64];
    std::snprintf(b, sizeof(b), "%.9f", v);
    return std::string(b);
  };
  for (const auto& c : comment) f << "# " << c << "\n";
  f << "base_stations:\n";
  for (const auto& s : stations) {
    const Vec3& p = s.bs.p_in_world;
    f << "  - {id: " << s.bs.id << ", position_m: [" << num(p.x()) << ", " << num(p.y()) << ", " << num(p.z())
      << "], prs_id: " << s.prs_id << ", comb_offset: " << s.comb_offset;
    if (s.position_sigma_m) f << ", position_sigma_m: " << num(*s.position_sigma_m);
    if (s.clock_offset_ns) f << ", clock_offset_ns: " << num(*s.clock_offset_ns);
    if (s.range_bias_m) f << ", range_bias_m: " << num(*s.range_bias_m);
    f << "}\n";
  }
  f.flush();
  if (!f) throw ConfigError(path + ": write failed");
}

}  // namespace til
