#include "toa_imu_localization/estimation/heading_search.h"

#include <algorithm>

#include <Eigen/Geometry>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "toa_imu_localization/common/param_table.h"

namespace til {
namespace pipeline {

namespace {

double yawOf(const Mat3& R) { return std::atan2(R(1, 0), R(0, 0)); }

double angleDiff(double a, double b) { return std::abs(std::remainder(a - b, 2.0 * M_PI)); }

}  // namespace

std::vector<std::string> HeadingSearchParams::validate() const {
  std::vector<std::string> p;
  if (hypotheses < 1) p.push_back("heading_hypotheses must be >= 1");
  if (!(z_cap > 0.0) || !std::isfinite(z_cap)) p.push_back("heading search z_cap must be positive and finite");
  if (!(decide_margin > 0.0) || !std::isfinite(decide_margin)) p.push_back("heading_decide_margin must be positive");
  if (!(decide_ratio >= 1.0) || !std::isfinite(decide_ratio)) p.push_back("heading decide_ratio must be >= 1");
  if (!(max_search_s > 0.0)) p.push_back("heading_max_search_s must be positive");
  if (!(merge_yaw_rad >= 0.0) || !(merge_pos_m >= 0.0)) p.push_back("heading merge thresholds must be >= 0");
  if (threads < 0) p.push_back("heading_threads must be >= 0 (0: one per CPU)");
  return p;
}

HeadingSearch::HeadingSearch(std::vector<std::shared_ptr<StreamEstimator>> inner, const HeadingSearchParams& p)
    : p_(p), inner_(std::move(inner)) {
  throwIfInvalid("heading search parameters", p_.validate());
  if (inner_.size() != size_t(p_.hypotheses))
    throw std::invalid_argument("HeadingSearch: " + std::to_string(inner_.size()) + " estimators for " +
                                std::to_string(p_.hypotheses) + " hypotheses");
  for (const auto& e : inner_)
    if (!e || e->initialized()) throw std::invalid_argument("HeadingSearch needs fresh estimators");
}

void HeadingSearch::initialize(const NavState& x0) { start(x0, nullptr); }
void HeadingSearch::initializeWith(const NavState& x0, const InitialSigmas& s) { start(x0, &s); }

void HeadingSearch::start(const NavState& x0, const InitialSigmas* s) {
  if (initialized_) throw std::logic_error("HeadingSearch::initialize called twice");
  const size_t n = inner_.size();
  for (size_t i = 0; i < n; ++i) {
    const double off = 2.0 * M_PI * double(i) / double(n);
    NavState xi = x0;
    // Turn the vehicle about the world vertical (through its own position): attitude and velocity.
    const Mat3 Rz = Eigen::AngleAxisd(off, Vec3::UnitZ()).toRotationMatrix();
    xi.pose.R_world_body = Rz * x0.pose.R_world_body;
    xi.v_world = Rz * x0.v_world;
    // A hypothesis' warnings wait for the end of its step (it may run on another thread).
    notes_.push_back(std::make_shared<std::vector<std::string>>());
    if (warn_ && n > 1)
      inner_[i]->setWarningHandler([notes = notes_.back()](const std::string& m) { notes->push_back(m); });
    else if (warn_)
      inner_[i]->setWarningHandler(warn_);
    if (s) inner_[i]->initializeWith(xi, *s);
    else inner_[i]->initialize(xi);
    offset_.push_back(off);
    yaw_.push_back(yawOf(xi.pose.R_world_body));
    pos_.push_back(xi.pose.p_body_in_world);
    score_.push_back(0.0);
  }
  t0_ = x0.t_s;
  initialized_ = true;
  best_ = 0;
  passOnNotes();
  if (n == 1) {
    decided_after_s_ = 0.0;
    determined_ = true;  // one hypothesis: the given heading
  } else {
    int cpus = p_.threads > 0 ? p_.threads : std::max(1, int(std::thread::hardware_concurrency()));
    for (const auto& h : inner_)
      if (!h->stepsConcurrently()) cpus = 1;  // shared global state: in turn
    pool_ = std::make_unique<WorkerPool>(std::min(cpus, int(n)));
  }
}

void HeadingSearch::passOnNotes() {
  for (auto& notes : notes_) {
    if (warn_)
      for (const auto& m : *notes) warn_(m);
    notes->clear();
  }
}

void HeadingSearch::finish() {
  best().finish();
  passOnNotes();
}

HeadingSearch::~HeadingSearch() {
  retired_.clear();
  for (auto& t : reapers_)
    if (t.joinable()) t.join();
}

void HeadingSearch::releaseRetired() {
  if (retired_.empty()) return;
  reapers_.emplace_back([batch = std::move(retired_)]() mutable { batch.clear(); });
  retired_.clear();
}

void HeadingSearch::drop(size_t i) {
  retire(std::move(inner_[i]));
  inner_.erase(inner_.begin() + long(i));
  notes_.erase(notes_.begin() + long(i));
  score_.erase(score_.begin() + long(i));
  offset_.erase(offset_.begin() + long(i));
  yaw_.erase(yaw_.begin() + long(i));
  pos_.erase(pos_.begin() + long(i));
  if (best_ >= inner_.size()) best_ = 0;
}

std::optional<StreamUpdate> HeadingSearch::step(const Epoch& e) {
  if (!initialized_) throw std::logic_error("HeadingSearch::step before initialize");
  if (decided()) return inner_.front()->step(e);
  std::vector<std::optional<StreamUpdate>> up(inner_.size());
  // Every hypothesis steps at once; what each one gives (its update, its failure, its warnings) is then taken in
  // the hypotheses' order, as a step in turn would.
  std::vector<std::string> error(inner_.size());
  std::vector<char> failed(inner_.size(), 0);
  pool_->run(inner_.size(), [&](size_t i) {
    try {
      up[i] = inner_[i]->step(e);
    } catch (const std::exception& ex) {
      error[i] = ex.what();
      failed[i] = 1;
    }
  });
  if (std::all_of(failed.begin(), failed.end(), [](char f) { return f != 0; })) {
    // None is left to go on with: the search fails as one estimator, its hypotheses kept as they are (the caller
    // still asks it for its name, trajectory and faults; dropping the last one left none to answer).
    for (size_t i = 0; i < inner_.size(); ++i) {
      if (warn_)
        for (const auto& m : *notes_[i]) warn_(m);
      notes_[i]->clear();
    }
    throw std::runtime_error("every heading hypothesis failed: " + error.back());
  }
  for (size_t i = 0, k = 0; i < inner_.size(); ++k) {
    if (warn_)
      for (const auto& m : *notes_[i]) warn_(m);
    notes_[i]->clear();
    if (failed[k]) {  // a hypothesis that fails numerically is out of the search
      drop(i);
      up.erase(up.begin() + long(i));
      fault("heading_hypothesis_failed", error[k]);
      continue;
    }
    if (up[i]) {
      for (const auto& in : up[i]->innovations) score_[i] += std::min(in.z * in.z, p_.z_cap * p_.z_cap);
      yaw_[i] = yawOf(up[i]->state.pose.R_world_body);
      pos_[i] = up[i]->state.pose.p_body_in_world;
    }
    ++i;
  }
  if (inner_.empty()) throw std::logic_error("HeadingSearch: no hypothesis left");  // excluded above
  // Merge hypotheses that became one (the worse-scored goes).
  for (size_t i = 0; i < inner_.size(); ++i)
    for (size_t j = i + 1; j < inner_.size();) {
      if (angleDiff(yaw_[i], yaw_[j]) < p_.merge_yaw_rad && (pos_[i] - pos_[j]).norm() < p_.merge_pos_m) {
        const size_t worse = score_[i] <= score_[j] ? j : i;
        drop(worse);
        up.erase(up.begin() + long(worse));
        if (worse == i) break;
      } else {
        ++j;
      }
    }
  best_ = 0;
  for (size_t i = 1; i < inner_.size(); ++i)
    if (score_[i] < score_[best_]) best_ = i;
  const auto trails = [&](size_t i) {
    return score_[i] - score_[best_] > p_.decide_margin && score_[i] >= p_.decide_ratio * score_[best_];
  };
  if (p_.prune && inner_.size() > 2) {
    // Hypotheses clearly worse than the best leave now (not the last two: their pair is the decision's).
    const std::shared_ptr<StreamEstimator> leader = inner_[best_];
    for (size_t i = inner_.size(); i-- > 0 && inner_.size() > 2;)
      if (inner_[i] != leader && trails(i)) {
        drop(i);
        up.erase(up.begin() + long(i));
      }
    best_ = size_t(std::find(inner_.begin(), inner_.end(), leader) - inner_.begin());
  }
  double second = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < inner_.size(); ++i)
    if (i != best_) second = std::min(second, score_[i]);
  const bool lead = second - score_[best_] > p_.decide_margin && second >= p_.decide_ratio * score_[best_];
  if (lead || e.t_s - t0_ > p_.max_search_s || inner_.size() == 1) {
    // At the time limit with several hypotheses still apart, the data did not tell the heading: the one kept is
    // a guess (the positions do not depend on it when the ranges carry them; the yaw may be wrong).
    determined_ = lead || inner_.size() == 1;
    if (warn_) {
      std::ostringstream os;
      os << "heading search: kept the hypothesis turned " << std::lround(offset_[best_] * 180.0 / M_PI)
         << " deg from the initial heading after " << (e.t_s - t0_) << " s (scores:";
      for (size_t i = 0; i < inner_.size(); ++i)
        os << " " << std::lround(offset_[i] * 180.0 / M_PI) << " deg " << std::lround(score_[i]);
      os << ")";
      if (!determined_) os << "; the heading is NOT determined by the data (no hypothesis led): the yaw is a guess";
      warn_(os.str());
    }
    const std::shared_ptr<StreamEstimator> keep = inner_[best_];
    const auto u = up[best_];
    const double off = offset_[best_];
    for (auto& h : inner_)
      if (h != keep) retire(std::move(h));
    inner_ = {keep};
    // One graph is left: it steps in the calling thread, its warnings passed on as they come.
    notes_.clear();
    if (warn_) keep->setWarningHandler(warn_);
    pool_.reset();
    score_ = {0.0};
    offset_ = {off};
    yaw_.resize(1);
    pos_.resize(1);
    best_ = 0;
    decided_after_s_ = e.t_s - t0_;
    releaseRetired();
    return u;
  }
  releaseRetired();
  return up[best_];
}

std::map<std::string, double> HeadingSearch::diagnostics() const {
  auto d = best().diagnostics();
  d["heading_hypotheses_left"] = double(inner_.size());
  d["heading_offset_deg"] = offset_[best_] * 180.0 / M_PI;
  d["heading_decided_after_s"] = decided_after_s_;
  d["heading_determined"] = decided() && !std::isnan(decided_after_s_) ? (determined_ ? 1.0 : 0.0) : 0.0;
  return d;
}

}  // namespace pipeline
}  // namespace til
