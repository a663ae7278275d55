#include "toa_imu_localization/sim/faults.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>

namespace til {
namespace pipeline {

namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream is(s);
  while (std::getline(is, cur, sep)) out.push_back(cur);
  return out;
}

double number(const std::string& s, const std::string& item) {
  size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != s.size() || !std::isfinite(v))
    throw std::invalid_argument("fault spec item '" + item + "': '" + s + "' is not a number");
  return v;
}

TimeWindow window(const std::string& v, const std::string& item) {
  const auto p = split(v, ':');
  if (p.size() != 2) throw std::invalid_argument("fault spec item '" + item + "': expected START:DURATION");
  TimeWindow w{number(p[0], item), number(p[1], item)};
  if (w.start_s < 0.0 || !(w.duration_s > 0.0))
    throw std::invalid_argument("fault spec item '" + item + "': start must be >= 0 and duration > 0");
  return w;
}

}  // namespace

FaultSpec FaultSpec::parse(const std::string& text) {
  FaultSpec f;
  for (const auto& item : split(text, ',')) {
    if (item.empty()) continue;
    const auto eq = item.find('=');
    if (eq == std::string::npos) throw std::invalid_argument("fault spec item '" + item + "': expected KEY=VALUE");
    const std::string k = item.substr(0, eq), v = item.substr(eq + 1);
    if (k == "outliers") {
      const auto p = split(v, ':');
      if (p.size() != 3) throw std::invalid_argument("fault spec item '" + item + "': expected FRACTION:MIN:MAX");
      f.outlier_fraction = number(p[0], item);
      f.outlier_min_m = number(p[1], item);
      f.outlier_max_m = number(p[2], item);
      if (f.outlier_fraction < 0.0 || f.outlier_fraction > 1.0 || f.outlier_max_m < f.outlier_min_m)
        throw std::invalid_argument("fault spec item '" + item + "': fraction in [0, 1] and MIN <= MAX");
    } else if (k == "outage") {
      const auto at = v.find('@');
      if (at == std::string::npos) throw std::invalid_argument("fault spec item '" + item + "': expected ID+ID@START:DUR");
      f.outage_bs.clear();
      for (const auto& id : split(v.substr(0, at), '+')) f.outage_bs.push_back(int(number(id, item)));
      f.outage = window(v.substr(at + 1), item);
    } else if (k == "imu_gap") {
      f.imu_gaps.push_back(window(v, item));
    } else if (k == "gt_gap") {
      f.gt_gaps.push_back(window(v, item));
    } else if (k == "random_imu_gaps") {
      const auto p = split(v, ':');
      if (p.size() != 3) throw std::invalid_argument("fault spec item '" + item + "': expected N:MIN:MAX");
      f.random_imu_gaps = int(number(p[0], item));
      f.random_gap_min_s = number(p[1], item);
      f.random_gap_max_s = number(p[2], item);
      if (f.random_imu_gaps < 0 || !(f.random_gap_min_s > 0.0) || f.random_gap_max_s < f.random_gap_min_s)
        throw std::invalid_argument("fault spec item '" + item + "': N >= 0 and 0 < MIN <= MAX");
    } else if (k == "shuffle_imu") {
      f.shuffle_imu_fraction = number(v, item);
      if (f.shuffle_imu_fraction < 0.0 || f.shuffle_imu_fraction > 1.0)
        throw std::invalid_argument("fault spec item '" + item + "': fraction in [0, 1]");
    } else if (k == "drop_imu") {
      f.drop_imu_fraction = number(v, item);
      if (f.drop_imu_fraction < 0.0 || f.drop_imu_fraction >= 1.0)
        throw std::invalid_argument("fault spec item '" + item + "': fraction in [0, 1)");
    } else if (k == "seed") {
      f.seed = std::uint64_t(number(v, item));
    } else {
      throw std::invalid_argument("fault spec item '" + item + "': unknown key '" + k +
                                  "' (outliers, outage, imu_gap, random_imu_gaps, gt_gap, shuffle_imu, drop_imu, seed)");
    }
  }
  return f;
}

bool FaultSpec::empty() const {
  return outlier_fraction == 0.0 && outage_bs.empty() && imu_gaps.empty() && gt_gaps.empty() &&
         random_imu_gaps == 0 && shuffle_imu_fraction == 0.0 && drop_imu_fraction == 0.0;
}

std::string FaultSpec::str() const {
  std::ostringstream os;
  auto sep = [&] { if (os.tellp() > 0) os << ","; };
  if (outlier_fraction > 0) sep(), os << "outliers=" << outlier_fraction << ":" << outlier_min_m << ":" << outlier_max_m;
  if (!outage_bs.empty()) {
    sep();
    os << "outage=";
    for (size_t i = 0; i < outage_bs.size(); ++i) os << (i ? "+" : "") << outage_bs[i];
    os << "@" << outage.start_s << ":" << outage.duration_s;
  }
  for (const auto& w : imu_gaps) sep(), os << "imu_gap=" << w.start_s << ":" << w.duration_s;
  if (random_imu_gaps > 0) sep(), os << "random_imu_gaps=" << random_imu_gaps << ":" << random_gap_min_s << ":" << random_gap_max_s;
  for (const auto& w : gt_gaps) sep(), os << "gt_gap=" << w.start_s << ":" << w.duration_s;
  if (shuffle_imu_fraction > 0) sep(), os << "shuffle_imu=" << shuffle_imu_fraction;
  if (drop_imu_fraction > 0) sep(), os << "drop_imu=" << drop_imu_fraction;
  if (!empty()) sep(), os << "seed=" << seed;
  return os.str();
}

FaultCounts applyToDataset(const FaultSpec& spec, double t0, Dataset* data) {
  FaultCounts c;
  c.imu_gaps = spec.imu_gaps;
  // One stream for the dataset faults, another for the ranges: adding outliers leaves the gaps where they were.
  std::mt19937_64 rng(spec.seed * 7919ULL + 1);
  const double t_end = data->imu.empty() ? t0 : data->imu.back().t_s;
  if (spec.random_imu_gaps > 0 && t_end > t0 + 5.0) {
    std::uniform_real_distribution<double> start(2.0, t_end - t0 - spec.random_gap_max_s - 1.0);
    std::uniform_real_distribution<double> len(spec.random_gap_min_s, spec.random_gap_max_s);
    for (int i = 0; i < spec.random_imu_gaps; ++i) {
      const double s = start(rng);
      c.imu_gaps.push_back({s, len(rng)});
    }
  }
  auto inAny = [&](const std::vector<TimeWindow>& ws, double t) {
    for (const auto& w : ws)
      if (w.contains(t - t0)) return true;
    return false;
  };
  // Keep the exact ns stamps paired with their samples when they are there.
  auto filter = [&](auto& samples, std::vector<int64_t>& stamps, const std::vector<TimeWindow>& ws, size_t* removed) {
    const bool with_stamps = stamps.size() == samples.size();
    size_t w = 0;
    for (size_t i = 0; i < samples.size(); ++i) {
      if (inAny(ws, samples[i].t_s)) {
        ++*removed;
        continue;
      }
      samples[w] = samples[i];
      if (with_stamps) stamps[w] = stamps[i];
      ++w;
    }
    samples.resize(w);
    if (with_stamps) stamps.resize(w);
  };
  filter(data->imu, data->imu_stamps_ns, c.imu_gaps, &c.imu_removed);
  filter(data->groundtruth, data->groundtruth_stamps_ns, spec.gt_gaps, &c.gt_removed);
  if (spec.drop_imu_fraction > 0.0) {
    // After the first second (the estimator's start), like a subscriber queue overflowing under load.
    std::bernoulli_distribution drop(spec.drop_imu_fraction);
    const bool with_stamps = data->imu_stamps_ns.size() == data->imu.size();
    size_t w = 0;
    for (size_t i = 0; i < data->imu.size(); ++i) {
      if (data->imu[i].t_s > t0 + 1.0 && drop(rng)) {
        ++c.imu_removed;
        continue;
      }
      data->imu[w] = data->imu[i];
      if (with_stamps) data->imu_stamps_ns[w] = data->imu_stamps_ns[i];
      ++w;
    }
    data->imu.resize(w);
    if (with_stamps) data->imu_stamps_ns.resize(w);
  }
  if (spec.shuffle_imu_fraction > 0.0) {
    std::bernoulli_distribution swap(spec.shuffle_imu_fraction);
    const bool with_stamps = data->imu_stamps_ns.size() == data->imu.size();
    for (size_t i = 1; i + 1 < data->imu.size(); i += 2)
      if (data->imu[i].t_s > t0 + 1.0 && swap(rng)) {
        std::swap(data->imu[i], data->imu[i + 1]);
        if (with_stamps) std::swap(data->imu_stamps_ns[i], data->imu_stamps_ns[i + 1]);
        ++c.imu_swapped;
      }
  }
  return c;
}

void applyToRanges(const FaultSpec& spec, double t0, std::vector<RangeMeasurement>* ranges, FaultCounts* c) {
  RangeFaults(spec, t0).apply(ranges, c);
}

RangeFaults::RangeFaults(const FaultSpec& spec, double t0_s) : spec_(spec), t0_s_(t0_s), rng_(spec.seed * 104729ULL + 2) {}

void RangeFaults::apply(std::vector<RangeMeasurement>* ranges, FaultCounts* c) {
  const FaultSpec& spec = spec_;
  const double t0 = t0_s_;
  std::mt19937_64& rng = rng_;
  std::bernoulli_distribution outlier(spec.outlier_fraction);
  std::uniform_real_distribution<double> extra(spec.outlier_min_m, spec.outlier_max_m);
  size_t w = 0;
  for (size_t i = 0; i < ranges->size(); ++i) {
    RangeMeasurement r = (*ranges)[i];
    if (!spec.outage_bs.empty() && spec.outage.contains(r.t_s - t0) &&
        std::find(spec.outage_bs.begin(), spec.outage_bs.end(), r.bs_id) != spec.outage_bs.end()) {
      ++c->ranges_outage;
      continue;
    }
    // Drawn for every range (also when it is not detected), so that the outliers do not move with detections.
    const bool is_outlier = spec.outlier_fraction > 0.0 && outlier(rng);
    const double add = spec.outlier_fraction > 0.0 ? extra(rng) : 0.0;
    if (is_outlier && r.detected && std::isfinite(r.range_m)) {
      r.range_m += add;
      ++c->ranges_outlier;
    }
    (*ranges)[w++] = r;
  }
  ranges->resize(w);
}

}  // namespace pipeline
}  // namespace til
