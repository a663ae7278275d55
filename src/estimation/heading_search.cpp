#include "toa_imu_localization/estimation/heading_search.h"

#include <algorithm>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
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
  if (lag_epochs < 0) p.push_back("heading_lag_epochs must be >= 0 (0: every hypothesis at every epoch)");
  return p;
}

HeadingSearch::HeadingSearch(std::vector<std::shared_ptr<StreamEstimator>> inner, const HeadingSearchParams& p)
    : p_(p) {
  throwIfInvalid("heading search parameters", p_.validate());
  if (inner.size() != size_t(p_.hypotheses))
    throw std::invalid_argument("HeadingSearch: " + std::to_string(inner.size()) + " estimators for " +
                                std::to_string(p_.hypotheses) + " hypotheses");
  for (const auto& e : inner)
    if (!e || e->initialized()) throw std::invalid_argument("HeadingSearch needs fresh estimators");
  for (auto& e : inner) {
    slots_.push_back(std::make_shared<Slot>());
    slots_.back()->est = std::move(e);
  }
  out_ = slots_.front();
}

void HeadingSearch::initialize(const NavState& x0) { start(x0, nullptr); }
void HeadingSearch::initializeWith(const NavState& x0, const InitialSigmas& s) { start(x0, &s); }

void HeadingSearch::start(const NavState& x0, const InitialSigmas* s) {
  if (initialized_) throw std::logic_error("HeadingSearch::initialize called twice");
  const size_t n = slots_.size();
  for (size_t i = 0; i < n; ++i) {
    Slot& sl = *slots_[i];
    const double off = 2.0 * M_PI * double(i) / double(n);
    NavState xi = x0;
    // Turn the vehicle about the world vertical (through its own position): attitude and velocity.
    const Mat3 Rz = Eigen::AngleAxisd(off, Vec3::UnitZ()).toRotationMatrix();
    xi.pose.R_world_body = Rz * x0.pose.R_world_body;
    xi.v_world = Rz * x0.v_world;
    // A hypothesis' warnings wait for the commit of their epoch (it may step on another thread, ahead of it).
    if (warn_ && n > 1)
      sl.est->setWarningHandler([slot = &sl](const std::string& m) { slot->notes.push_back(m); });
    else if (warn_)
      sl.est->setWarningHandler(warn_);
    if (n > 1) sl.est->setSearching(true);
    if (s) sl.est->initializeWith(xi, *s);
    else sl.est->initialize(xi);
    sl.offset = off;
    sl.yaw = yawOf(xi.pose.R_world_body);
    sl.pos = xi.pose.p_body_in_world;
  }
  t0_ = x0.t_s;
  initialized_ = true;
  out_ = slots_.front();
  for (auto& sl : slots_) passOn(sl->notes);
  if (n == 1) {
    decided_ = true;
    decided_after_s_ = 0.0;
    determined_ = true;  // one hypothesis: the given heading
    return;
  }
  int cpus = p_.threads > 0 ? p_.threads : std::max(1, int(std::thread::hardware_concurrency()));
  for (const auto& sl : slots_)
    if (!sl->est->stepsConcurrently()) cpus = 1;  // shared global state: in turn, in the calling thread
  for (int i = 1; i < std::min(cpus, int(n)); ++i) workers_.emplace_back([this] { workLoop(); });
}

void HeadingSearch::passOn(std::vector<std::string>& notes) {
  if (warn_)
    for (const auto& m : notes) warn_(m);
  notes.clear();
}

HeadingSearch::SlotPtr HeadingSearch::pick(size_t limit) const {
  SlotPtr b;
  size_t bn = limit;
  for (const auto& s : slots_)
    if (!s->busy && !s->todo.empty() && stepped(*s) < bn) {
      b = s;
      bn = stepped(*s);
    }
  return b;
}

void HeadingSearch::stepNext(Slot& s, std::unique_lock<std::mutex>& lk) {
  s.busy = true;
  const Epoch e = std::move(s.todo.front());
  s.todo.pop_front();
  const std::shared_ptr<StreamEstimator> est = s.est;
  lk.unlock();
  Result r;
  if (s.failed) {
    r.failed = true;
    r.error = "failed at an earlier epoch";
  } else {
    try {
      r.up = est->step(e);
    } catch (const std::exception& ex) {
      r.failed = true;
      r.error = ex.what();
      s.failed = true;
    }
  }
  r.notes.swap(s.notes);
  lk.lock();
  s.done.push_back(std::move(r));
  s.busy = false;
  cv_.notify_all();
}

void HeadingSearch::workLoop() {
  std::unique_lock<std::mutex> lk(m_);
  while (!stop_) {
    const SlotPtr s = pick(std::numeric_limits<size_t>::max());
    if (s) stepNext(*s, lk);
    else cv_.wait(lk);
  }
}

void HeadingSearch::stopWorkers() {
  {
    std::lock_guard<std::mutex> lk(m_);
    stop_ = true;
  }
  cv_.notify_all();
  for (auto& t : workers_)
    if (t.joinable()) t.join();
  workers_.clear();
}

void HeadingSearch::helpUntil(size_t n) {
  std::unique_lock<std::mutex> lk(m_);
  for (;;) {
    if (std::all_of(slots_.begin(), slots_.end(), [&](const SlotPtr& s) { return stepped(*s) >= n; })) return;
    const SlotPtr s = pick(n);
    if (s) stepNext(*s, lk);
    else cv_.wait(lk);
  }
}

void HeadingSearch::catchUp(const SlotPtr& s) {
  std::unique_lock<std::mutex> lk(m_);
  while (stepped(*s) < given_ || s->busy) {
    if (!s->busy) stepNext(*s, lk);
    else cv_.wait(lk);
  }
}

HeadingSearch::~HeadingSearch() {
  stopWorkers();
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
  retired_.push_back(slots_[i]->est);
  slots_.erase(slots_.begin() + long(i));
}

std::optional<StreamUpdate> HeadingSearch::commit() {
  helpUntil(committed_ + 1);
  std::unique_lock<std::mutex> lk(m_);
  const size_t n = slots_.size();
  std::vector<Result> r(n);
  for (size_t i = 0; i < n; ++i) {
    r[i] = std::move(slots_[i]->done.front());
    slots_[i]->done.pop_front();
  }
  const double t = times_.front();
  times_.pop_front();
  ++committed_;
  if (std::all_of(r.begin(), r.end(), [](const Result& x) { return x.failed; })) {
    // None is left to go on with: the search fails as one estimator, its hypotheses kept as they are (the caller
    // still asks it for its name, trajectory and faults; dropping the last one left none to answer).
    for (auto& x : r) passOn(x.notes);
    throw std::runtime_error("every heading hypothesis failed: " + r.back().error);
  }
  std::vector<std::optional<StreamUpdate>> up;
  for (size_t i = 0, k = 0; k < n; ++k) {
    passOn(r[k].notes);
    if (r[k].failed) {  // a hypothesis that fails numerically is out of the search
      drop(i);
      fault("heading_hypothesis_failed", r[k].error);
      continue;
    }
    Slot& s = *slots_[i];
    if (r[k].up) {
      for (const auto& in : r[k].up->innovations) s.score += std::min(in.z * in.z, p_.z_cap * p_.z_cap);
      s.yaw = yawOf(r[k].up->state.pose.R_world_body);
      s.pos = r[k].up->state.pose.p_body_in_world;
    }
    up.push_back(std::move(r[k].up));
    ++i;
  }
  const auto score = [&](size_t i) { return slots_[i]->score; };
  // Merge hypotheses that became one (the worse-scored goes).
  for (size_t i = 0; i < slots_.size(); ++i)
    for (size_t j = i + 1; j < slots_.size();) {
      if (angleDiff(slots_[i]->yaw, slots_[j]->yaw) < p_.merge_yaw_rad &&
          (slots_[i]->pos - slots_[j]->pos).norm() < p_.merge_pos_m) {
        const size_t worse = score(i) <= score(j) ? j : i;
        drop(worse);
        up.erase(up.begin() + long(worse));
        if (worse == i) break;
      } else {
        ++j;
      }
    }
  size_t best = 0;
  for (size_t i = 1; i < slots_.size(); ++i)
    if (score(i) < score(best)) best = i;
  if (p_.prune && slots_.size() > 2) {
    // Hypotheses clearly worse than the best leave now (not the last two: their pair is the decision's).
    const SlotPtr leader = slots_[best];
    const double lead_score = leader->score;
    for (size_t i = slots_.size(); i-- > 0 && slots_.size() > 2;)
      if (slots_[i] != leader && score(i) - lead_score > p_.decide_margin && score(i) >= p_.decide_ratio * lead_score) {
        drop(i);
        up.erase(up.begin() + long(i));
      }
    best = size_t(std::find(slots_.begin(), slots_.end(), leader) - slots_.begin());
  }
  double second = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < slots_.size(); ++i)
    if (i != best) second = std::min(second, score(i));
  const bool lead = second - score(best) > p_.decide_margin && second >= p_.decide_ratio * score(best);
  out_ = slots_[best];
  if (lead || t - t0_ > p_.max_search_s || slots_.size() == 1) {
    // At the time limit with several hypotheses still apart, the data did not tell the heading: the one kept is
    // a guess (the positions do not depend on it when the ranges carry them; the yaw may be wrong).
    determined_ = lead || slots_.size() == 1;
    if (warn_) {
      std::ostringstream os;
      os << "heading search: kept the hypothesis turned " << std::lround(out_->offset * 180.0 / M_PI)
         << " deg from the initial heading after " << (t - t0_) << " s (scores:";
      for (const auto& sl : slots_) os << " " << std::lround(sl->offset * 180.0 / M_PI) << " deg " << std::lround(sl->score);
      os << ")";
      if (!determined_) os << "; the heading is NOT determined by the data (no hypothesis led): the yaw is a guess";
      warn_(os.str());
    }
    for (size_t i = slots_.size(); i-- > 0;)
      if (slots_[i] != out_) drop(i);
    out_->score = 0.0;
    decided_ = true;
    decided_after_s_ = t - t0_;
    stop_ = true;  // the workers leave after the step they are in (joined at the end)
    cv_.notify_all();
  }
  return up[best];
}

std::optional<StreamUpdate> HeadingSearch::settle(bool throw_failure) {
  const SlotPtr k = out_;
  catchUp(k);
  std::unique_lock<std::mutex> lk(m_);
  std::optional<StreamUpdate> last;
  std::string error;
  for (auto& r : k->done) {
    passOn(r.notes);
    if (r.failed && error.empty()) error = r.error;
    last = std::move(r.up);
  }
  k->done.clear();
  committed_ = given_;
  times_.clear();
  // One graph is left: it steps in the calling thread, its warnings passed on as they come.
  if (warn_) k->est->setWarningHandler(warn_);
  k->est->setSearching(false);
  lk.unlock();
  if (!error.empty() && throw_failure) throw std::runtime_error(error);
  return last;
}

std::vector<HeadingSearch::SlotPtr> HeadingSearch::ranking() const {
  std::vector<SlotPtr> r = slots_;
  std::stable_sort(r.begin(), r.end(), [](const SlotPtr& a, const SlotPtr& b) { return a->score < b->score; });
  return r;
}

std::optional<StreamUpdate> HeadingSearch::step(const Epoch& e) {
  if (!initialized_) throw std::logic_error("HeadingSearch::step before initialize");
  if (decided_) return out_->est->step(e);
  {
    std::lock_guard<std::mutex> lk(m_);
    for (const auto& s : slots_) s->todo.push_back(e);
    times_.push_back(e.t_s);
    ++given_;
  }
  cv_.notify_all();
  struct Release {
    HeadingSearch* s;
    ~Release() { s->releaseRetired(); }
  } release{this};
  const size_t lag = size_t(p_.lag_epochs);
  const size_t target = given_ > lag ? given_ - lag : 0;  // epochs before this one are committed now
  std::optional<StreamUpdate> last;
  while (committed_ < target) {
    last = commit();
    if (decided_) return settle(true);
  }
  if (lag == 0) return last;  // in lockstep: the best hypothesis' update at this very epoch
  // The best as of the last commit, brought up to this epoch in the calling thread; if it has failed since, the
  // next best.
  for (const SlotPtr& s : ranking()) {
    catchUp(s);
    std::lock_guard<std::mutex> lk(m_);
    if (!s->done.back().failed) {
      out_ = s;
      return s->done.back().up;
    }
  }
  // Every one has failed since the last commit: the epochs up to this one are committed now, which drops the
  // failed ones (or fails the search, as one estimator, if they all failed at once).
  while (committed_ < given_) {
    last = commit();
    if (decided_) return settle(true);
  }
  return last;
}

void HeadingSearch::finish() {
  if (!decided_) {
    while (committed_ < given_ && !decided_) commit();
    if (decided_) settle(false);
    releaseRetired();
  }
  stopWorkers();
  best().finish();
  passOn(out_->notes);
}

std::map<std::string, double> HeadingSearch::diagnostics() const {
  auto d = best().diagnostics();
  d["heading_hypotheses_left"] = double(slots_.size());
  d["heading_offset_deg"] = out_->offset * 180.0 / M_PI;
  d["heading_decided_after_s"] = decided_after_s_;
  d["heading_determined"] = decided_ && !std::isnan(decided_after_s_) ? (determined_ ? 1.0 : 0.0) : 0.0;
  return d;
}

}  // namespace pipeline
}  // namespace til
