#include "toa_imu_localization/estimation/integrity.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <sstream>

#include "toa_imu_localization/common/param_table.h"

namespace til {
namespace pipeline {

const char* toString(IntegrityState s) {
  switch (s) {
    case IntegrityState::kOk: return "ok";
    case IntegrityState::kDegraded: return "degraded";
    case IntegrityState::kLost: return "lost";
  }
  return "?";
}

std::vector<std::string> IntegrityParams::validate() const {
  std::vector<std::string> p;
  auto pos = [&](double v, const char* n) {
    if (!(v > 0.0) || !std::isfinite(v)) p.push_back(std::string(n) + " must be positive and finite");
  };
  pos(window_s, "integrity_window_s");
  pos(outlier_z, "integrity_outlier_z");
  pos(lost_after_s, "integrity_lost_after_s");
  pos(station_window_s, "integrity_station_window_s");
  if (!(degraded_fraction > 0.0 && degraded_fraction <= lost_fraction && lost_fraction <= 1.0))
    p.push_back("integrity fractions: need 0 < integrity_degraded_fraction <= integrity_lost_fraction <= 1");
  if (!(station_fraction > 0.0 && station_fraction <= 1.0)) p.push_back("integrity_station_fraction must be in (0, 1]");
  return p;
}

IntegrityMonitor::IntegrityMonitor(const IntegrityParams& p) : p_(p) {
  throwIfInvalid("integrity parameters", p_.validate());
}

void IntegrityMonitor::flagStations(const std::vector<int>& ids, double until_t_s, const std::string& why) {
  flagged_ = ids;
  flagged_until_ = until_t_s;
  flagged_why_ = why;
}

double IntegrityMonitor::statisticWithout(int id) const {
  size_t n = 0, out = 0;
  for (const auto& e : win_)
    if (e.t >= last_t_ - p_.window_s && e.a != id && e.b != id) ++n, out += e.outlier;
  return n ? double(out) / double(n) : std::numeric_limits<double>::quiet_NaN();
}

void IntegrityMonitor::forget(int id) {
  win_.erase(std::remove_if(win_.begin(), win_.end(), [id](const Entry& e) { return e.a == id || e.b == id; }),
             win_.end());
  for (auto* v : {&suspects_, &inconsistent_}) v->erase(std::remove(v->begin(), v->end(), id), v->end());
}

void IntegrityMonitor::clear() {
  flagged_.clear();
  flagged_until_ = -1e300;
  win_.clear();
  state_ = IntegrityState::kOk;
  stat_ = 0.0;
  lost_since_ = -1.0;
  last_range_t_ = first_t_ = last_t_ = -1e300;
  suspects_.clear();
  inconsistent_.clear();
  reason_.clear();
}

IntegrityState IntegrityMonitor::add(double t, const std::vector<RangeInnovation>& in) {
  if (first_t_ < -1e299) first_t_ = t;
  last_t_ = t;
  for (const auto& r : in)
    if (std::isfinite(r.z)) win_.push_back({t, r.bs_id, r.ref_bs_id, std::abs(r.z) > p_.outlier_z});
  if (!in.empty()) last_range_t_ = t;
  const double keep = std::max(p_.window_s, p_.station_window_s);
  while (!win_.empty() && win_.front().t < t - keep) win_.pop_front();
  size_t n = 0, out = 0;
  std::map<int, std::pair<size_t, size_t>> per;  // station -> (measurements, outliers) over station_window_s
  for (const auto& e : win_) {
    if (e.t >= t - p_.window_s) {
      ++n;
      out += e.outlier;
    }
    if (e.t >= t - p_.station_window_s)
      for (const int id : {e.a, e.b})
        if (id != 0) {
          ++per[id].first;
          per[id].second += e.outlier;
        }
  }
  stat_ = n ? double(out) / double(n) : std::numeric_limits<double>::quiet_NaN();
  suspects_.clear();
  for (const auto& kv : per)
    if (kv.second.first >= p_.station_min && double(kv.second.second) >= p_.station_fraction * double(kv.second.first))
      suspects_.push_back(kv.first);
  std::ostringstream why;
  IntegrityState s = IntegrityState::kOk;
  if (n >= p_.min_ranges && stat_ >= p_.lost_fraction) {
    if (lost_since_ < 0) lost_since_ = t;
  } else {
    lost_since_ = -1.0;
  }
  if (lost_since_ >= 0 && t - lost_since_ >= p_.lost_after_s) {
    s = IntegrityState::kLost;
    why << "outliers " << int(std::round(100 * stat_)) << " % of the ranges for " << (t - lost_since_) << " s";
  } else if (n >= p_.min_ranges && stat_ >= p_.degraded_fraction) {
    s = IntegrityState::kDegraded;
    why << "outliers " << int(std::round(100 * stat_)) << " % of the ranges over " << p_.window_s << " s";
  } else if (n < p_.min_ranges && t - std::max(last_range_t_, first_t_) >= p_.window_s) {
    s = IntegrityState::kDegraded;
    why << "no ranges for " << (t - std::max(last_range_t_, first_t_)) << " s";
  }
  // A suspect station is named whatever the overall fraction (a moved or failing anchor): with only the
  // suspects' measurements bad, the estimate can still be right, but it depends on them.
  // (Only stations clearly worse than the rest: at least two stations must not be suspected.)
  if (!suspects_.empty() && per.size() >= suspects_.size() + 2) {
    if (s == IntegrityState::kOk) s = IntegrityState::kDegraded;
    if (!why.str().empty()) why << "; ";
    why << "station" << (suspects_.size() > 1 ? "s" : "");
    for (const int id : suspects_) why << " " << id;
    why << " inconsistent (outliers in >= " << int(std::round(100 * p_.station_fraction)) << " % of its ranges over "
        << p_.station_window_s << " s)";
  } else {
    suspects_.clear();
  }
  inconsistent_ = suspects_;
  // A flagged station stays so past until_t_s while over a quarter of its innovations are outliers (it has not
  // been shown consistent since).
  if (!flagged_.empty() && t > flagged_until_) {
    std::vector<int> still;
    for (const int id : flagged_) {
      const auto it = per.find(id);
      if (it != per.end() && it->second.first >= p_.station_min && 4 * it->second.second >= it->second.first)
        still.push_back(id);
    }
    flagged_ = still;
    if (!flagged_.empty()) flagged_until_ = t;
  }
  if (!flagged_.empty() && t <= flagged_until_) {
    if (s == IntegrityState::kOk) s = IntegrityState::kDegraded;
    for (const int id : flagged_)
      if (std::find(suspects_.begin(), suspects_.end(), id) == suspects_.end()) suspects_.push_back(id);
    if (!why.str().empty()) why << "; ";
    why << flagged_why_;
  }
  state_ = s;
  reason_ = why.str();
  return state_;
}

void StationExclusion::exclude(int id, double t_s) {
  if (!out_.count(id)) out_[id] = Out{t_s, {}};
}

void StationExclusion::addResidual(int id, double t_s, double z) {
  const auto it = out_.find(id);
  if (it == out_.end() || !std::isfinite(z)) return;
  auto& q = it->second.seen;
  q.push_back({t_s, std::abs(z) > p_.outlier_z});
  while (!q.empty() && q.front().first < t_s - p_.station_window_s) q.pop_front();
}

std::vector<int> StationExclusion::readmit(double t_s) {
  std::vector<int> back;
  for (auto it = out_.begin(); it != out_.end();) {
    const auto& o = it->second;
    size_t n = 0, bad = 0;
    for (const auto& e : o.seen)
      if (e.first >= t_s - p_.station_window_s) ++n, bad += e.second;
    if (t_s - o.since >= p_.station_window_s && n >= p_.station_min && 4 * bad < n) {
      back.push_back(it->first);
      it = out_.erase(it);
    } else {
      ++it;
    }
  }
  return back;
}

std::vector<int> StationExclusion::ids() const {
  std::vector<int> v;
  for (const auto& kv : out_) v.push_back(kv.first);
  return v;
}

IntegritySummary summarizeIntegrity(const std::vector<IntegrityRow>& rows, double t_end) {
  IntegritySummary s;
  s.time_s = {{"ok", 0.0}, {"degraded", 0.0}, {"lost", 0.0}};
  for (size_t i = 0; i < rows.size(); ++i) {
    const double t1 = i + 1 < rows.size() ? rows[i + 1].t_s : std::max(t_end, rows[i].t_s);
    s.time_s[toString(rows[i].state)] += std::max(0.0, t1 - rows[i].t_s);
    if (rows[i].state == IntegrityState::kOk) s.ever_ok = true;
    if (i > 0 && rows[i - 1].state == IntegrityState::kOk && rows[i].state != IntegrityState::kOk) ++s.alarms;
  }
  if (!rows.empty()) s.final_state = toString(rows.back().state);
  return s;
}

}  // namespace pipeline
}  // namespace til
