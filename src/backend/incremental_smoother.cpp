#include "toa_imu_localization/backend/incremental_smoother.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdint>
#include <cmath>
#include <queue>
#include <set>
#include <stdexcept>

#include "toa_imu_localization/backend/batch_solver.h"
#include "toa_imu_localization/backend/prior_factors.h"
#include "toa_imu_localization/common/param_table.h"

namespace til {
namespace backend {

std::vector<std::string> SmootherParams::validate() const {
  std::vector<std::string> p;
  if (!(relinearize_threshold > 0.0)) p.push_back("relinearize_threshold must be > 0");
  if (relinearize_skip < 1) p.push_back("relinearize_skip must be >= 1");
  if (!(wildfire_threshold >= 0.0)) p.push_back("wildfire_threshold must be >= 0");
  if (!(damping_initial > 0.0)) p.push_back("damping_initial must be > 0");
  if (damping_max_tries < 1) p.push_back("damping_max_tries must be >= 1");
  if (relinearize_max_reach < 0) p.push_back("relinearize_max_reach must be >= 0 (0: unlimited)");
  if (relinearize_max_depth < 0) p.push_back("relinearize_max_depth must be >= 0 (0: unlimited)");
  if (!(relinearize_deep_factor >= 1.0)) p.push_back("relinearize_deep_factor must be >= 1");
  if (backsubstitute_max_groups < 0) p.push_back("backsubstitute_max_groups must be >= 0 (0: unlimited)");
  if (window_groups < 0) p.push_back("window_groups must be >= 0 (0: the full smoother)");
  if (marginalize_max_groups < 0 || marginalize_max_groups == 1)
    p.push_back("marginalize_max_groups must be 0 (no limit) or >= 2 (an update adds a group)");
  if (!(refine_frontal_budget_mb >= 0.0) || !std::isfinite(refine_frontal_budget_mb))
    p.push_back("refine_frontal_budget_mb must be >= 0 and finite");
  if (!(refine_cost_tolerance >= 0.0) || !std::isfinite(refine_cost_tolerance))
    p.push_back("refine_cost_tolerance must be >= 0 and finite (0: not tested)");
  return p;
}

namespace {

// Cholesky factor of the leading d x d block of F (lower triangle read) plus lambda on the diagonal, into L.
// False if a pivot is not positive and finite. Unblocked: the blocks here are small (d = 3..15), where Eigen's
// blocked LLT spends more on its bookkeeping than on the arithmetic.
bool choleskyLower(const MatX& F, int d, double lambda, MatX& L) {
  L.setZero();
  for (int j = 0; j < d; ++j) {
    double djj = F(j, j) + lambda - L.row(j).head(j).squaredNorm();
    if (!(djj > 0.0) || !std::isfinite(djj)) return false;
    const double ljj = std::sqrt(djj);
    L(j, j) = ljj;
    for (int i = j + 1; i < d; ++i) L(i, j) = (F(i, j) - L.row(i).head(j).dot(L.row(j).head(j))) / ljj;
  }
  return true;
}

// The lower triangle of a square matrix packed by rows (entry (r, c), r >= c, at r (r + 1) / 2 + c), and back.
// Into p (resized; its memory reused when the size is the same, as for most eliminations).
void packLower(const MatX& M, VecX& p) {
  const long n = M.rows();
  p.resize(n * (n + 1) / 2);
  for (long r = 0, o = 0; r < n; ++r)
    for (long c = 0; c <= r; ++c) p[o++] = M(r, c);
}
MatX unpackLower(const VecX& p, long n) {
  MatX M = MatX::Zero(n, n);
  for (long r = 0, o = 0; r < n; ++r)
    for (long c = 0; c <= r; ++c) M(r, c) = p[o++];
  return M;
}
MatX unpackSymmetric(const VecX& p, long n) {
  MatX M(n, n);
  for (long r = 0, o = 0; r < n; ++r)
    for (long c = 0; c <= r; ++c, ++o) M(r, c) = M(c, r) = p[o];
  return M;
}

}  // namespace

const char* toString(UpdateStatus s) {
  switch (s) {
    case UpdateStatus::kOk: return "ok";
    case UpdateStatus::kDamped: return "damped";
    case UpdateStatus::kFailed: return "failed";
  }
  return "?";
}

IncrementalSmoother::IncrementalSmoother(const SmootherParams& params) : params_(params) {
  const auto problems = params_.validate();
  if (!problems.empty()) {
    std::string msg = "SmootherParams:";
    for (const auto& s : problems) msg += " " + s + ";";
    throw std::invalid_argument(msg);
  }
  groups_.emplace_back();
  groups_[0].pos = LONG_MAX;  // the root group is eliminated last
}

void IncrementalSmoother::setParams(const SmootherParams& p) {
  throwIfInvalid("smoother parameters", p.validate());
  params_ = p;
}

bool IncrementalSmoother::perFactorRoot(int v) const {
  const Var& var = vars_[v];
  return params_.root_relinearize_per_factor && !refining_ && var.group == 0 &&
         lin_.at(var.key).kind != VarKind::kPose;
}

void IncrementalSmoother::linearizeFactor(const FactorRec& fr) const {
  // The points of its per-factor roots at its epoch (the last one taken at or before it).
  thread_local std::vector<std::pair<size_t, const Variable*>> moved;
  moved.clear();
  if (!root_points_.empty())
    for (size_t i = 0; i < fr.vars.size(); ++i) {
      const auto it = root_points_.find(fr.vars[i]);
      if (it == root_points_.end()) continue;
      for (auto e = it->second.rbegin(); e != it->second.rend(); ++e)
        if (e->first <= fr.root_epoch) {
          moved.push_back({i, &e->second});
          break;
        }
    }
  if (moved.empty()) {
    fr.f->linearize(lin_, fr.b, fr.A);
    fr.lin_valid = true;
    return;
  }
  // Linearised at x (lin_ but for those roots), then written for the delta relative to lin_: with s = x0 (-) x,
  // r ~ b + A (delta - s), so b -= A s (exact for a model linear in them).
  const std::vector<Key>& keys = fr.f->keys();
  thread_local Values x;
  for (Key k : keys) x.set(k, lin_.at(k));
  for (const auto& m : moved) x.set(keys[m.first], *m.second);
  fr.f->linearize(x, fr.b, fr.A);
  for (const auto& m : moved) fr.b.noalias() -= fr.A[m.first] * lin_.at(keys[m.first]).localCoordinates(*m.second);
  for (Key k : keys) x.erase(k);
  fr.lin_valid = true;
}

bool IncrementalSmoother::before(int a, int b) const {
  const Var& va = vars_[a];
  const Var& vb = vars_[b];
  const long pa = groups_[va.group].pos, pb = groups_[vb.group].pos;
  return pa != pb ? pa < pb : va.slot < vb.slot;
}

void IncrementalSmoother::assignFactorGroup(int fi) {
  FactorRec& fr = factors_[fi];
  int g = vars_[fr.vars[0]].group;
  for (int v : fr.vars)
    if (groups_[vars_[v].group].pos < groups_[g].pos) g = vars_[v].group;
  fr.group = g;
  groups_[g].factors.push_back(fi);
  for (int v : fr.vars) vars_[v].reach_pos = std::min(vars_[v].reach_pos, groups_[g].pos);
}

UpdateResult IncrementalSmoother::update(const FactorList& new_factors, const Values& new_values,
                                         const std::vector<Key>& root_keys) {
  const auto t0 = std::chrono::steady_clock::now();
  UpdateResult res;

  // ---- Validate before changing anything.
  for (const auto& kv : new_values)
    if (exists(kv.first)) throw std::invalid_argument("IncrementalSmoother::update: variable " + keyToString(kv.first) + " exists already");
  for (Key k : root_keys)
    if (!new_values.exists(k)) throw std::invalid_argument("IncrementalSmoother::update: root key " + keyToString(k) + " is not a new variable");
  for (const auto& f : new_factors) {
    if (!f) throw std::invalid_argument("IncrementalSmoother::update: null factor");
    for (Key k : f->keys())
      if (!exists(k) && !new_values.exists(k))
        throw std::invalid_argument("IncrementalSmoother::update: factor uses unknown variable " + keyToString(k));
  }
  ++update_count_;
  marginalized_.clear();

  // The groups to re-eliminate, as a list (the flags of groups_.size() per update would cost as much as the
  // graph is long).
  std::vector<int>& dirty = dirty_;
  dirty.clear();
  auto markDirty = [&](int g) { dirty.push_back(g); };

  // ---- Fluid relinearisation of variables whose delta moved beyond the threshold.
  if (update_count_ % size_t(params_.relinearize_skip) == 0) {
    const long depth_limit = params_.relinearize_max_depth > 0 ? params_.relinearize_max_depth : LONG_MAX;
    const long oldest_pos = live_order_.empty() ? next_pos_ : groups_[live_order_.front()].pos;
    // Relinearising a variable re-eliminates its factors' groups and every group above them: from the oldest of
    // them (reach_pos, or the oldest group kept in the bounded mode) to the newest. A variable reaching deeper
    // than the budget is relinearised only past the larger threshold (the root group, eliminated last, never is
    // deep). Once one does, or a late factor lands that deep, this update re-eliminates from there anyway: every
    // variable reaching no deeper is then relinearised at the normal threshold, for the price of its factors'
    // linearisation, instead of one at a time in later updates that each re-eliminate the same groups again.
    // A variable left stays at its linearisation point; it becomes a candidate again when its delta changes, and
    // refine() takes every one.
    auto reachOf = [&](const Var& var) { return std::max(var.reach_pos, oldest_pos); };
    // The full smoother's reach (in the bounded mode the window bounds it, once it is not over).
    const bool in_window = params_.window_groups > 0 && live_order_.size() <= size_t(params_.window_groups);
    const long max_reach = in_window ? 0 : params_.relinearize_max_reach;
    long floor_pos = next_pos_;  // the oldest group this update re-eliminates
    for (const auto& f : new_factors)
      for (Key k : f->keys()) {
        const int* vi = var_index_.find(k);
        if (vi && vars_[*vi].group != 0) floor_pos = std::min(floor_pos, groups_[vars_[*vi].group].pos);
      }
    relin_.clear();
    for (int v : candidates_) {
      Var& var = vars_[v];
      var.candidate = false;
      if (var.group < 0 || !var.delta.size()) continue;  // marginalised
      if (perFactorRoot(v)) {
        // Its factors' point moves to its estimate, for those linearised from now on; nothing is re-eliminated.
        const Variable& x0 = lin_.at(var.key);
        const auto it = root_points_.find(v);
        const VecX shift = it == root_points_.end() ? VecX::Zero(var.dim) : x0.localCoordinates(it->second.back().second);
        if ((var.delta - shift).lpNorm<Eigen::Infinity>() >= params_.relinearize_threshold && root_epoch_ < UINT16_MAX) {
          Variable x = x0;
          x.retract(var.delta.data());
          root_points_[v].push_back({++root_epoch_, x});
        }
        continue;
      }
      const double d = var.delta.lpNorm<Eigen::Infinity>();
      if (d < params_.relinearize_threshold) continue;
      const bool deep = var.group != 0 && next_pos_ - reachOf(var) > depth_limit;
      if (deep && max_reach > 0 && next_pos_ - reachOf(var) > max_reach) continue;
      if (deep && d < params_.relinearize_threshold * params_.relinearize_deep_factor) continue;
      relin_.push_back(v);
      var.candidate = true;  // taken (cleared below)
      // (A root variable counts as reaching the oldest group: its factors span the graph. Its own reach_pos
      // instead moved traj6's online ATE by +7 % for no gain elsewhere: docs/realtime.md.)
      floor_pos = std::min(floor_pos, var.group == 0 ? oldest_pos : reachOf(var));
    }
    for (int v : candidates_) {  // the deep ones within the groups re-eliminated anyway
      Var& var = vars_[v];
      if (var.candidate || var.group <= 0 || !var.delta.size() || reachOf(var) < floor_pos) continue;
      if (var.delta.lpNorm<Eigen::Infinity>() >= params_.relinearize_threshold) relin_.push_back(v);
    }
    for (int v : relin_) {
      Var& var = vars_[v];
      var.candidate = false;
      lin_.at(var.key).retract(var.delta.data());
      var.delta.setZero();
      if (!root_points_.empty()) root_points_.erase(v);  // (refine(): a root variable relinearised as any other)
      ++res.relinearized_variables;
      for (int fi : var.factors) {
        markDirty(factors_[fi].group);
        factors_[fi].lin_valid = false;
        factors_[fi].root_epoch = root_epoch_;
      }
    }
    candidates_.erase(std::remove_if(candidates_.begin(), candidates_.end(), [&](int v) { return !vars_[v].candidate; }),
                      candidates_.end());
  }

  // ---- New variables: root keys join group 0, the others form one new group at the end of the ordering.
  std::vector<Key> new_keys = new_values.keys();
  std::sort(new_keys.begin(), new_keys.end());
  std::set<Key> roots(root_keys.begin(), root_keys.end());
  int new_group = -1;
  for (Key k : new_keys) {
    const bool is_root = roots.count(k) != 0;
    int g = 0;
    if (!is_root) {
      if (new_group < 0) {
        new_group = newGroupSlot();
        groups_[new_group].pos = next_pos_++;
        live_order_.push_back(new_group);
      }
      g = new_group;
    }
    Var var;
    var.key = k;
    var.dim = new_values.at(k).dim();
    var.group = g;
    var.slot = int(groups_[g].vars.size());
    var.delta = VecX::Zero(var.dim);
    const int vi = newVarSlot();
    vars_[vi] = var;
    var_index_.set(k, vi);
    groups_[g].vars.push_back(vi);
    groups_[g].dim += var.dim;
    lin_.insert(k, new_values.at(k));
    markDirty(g);
    ++res.new_variables;
  }

  // ---- New factors.
  for (const auto& f : new_factors) {
    FactorRec fr;
    fr.f = f;
    fr.root_epoch = root_epoch_;
    for (Key k : f->keys()) fr.vars.push_back(var_index_.at(k));
    const int fi = newFactorSlot();
    factors_[fi] = fr;
    for (int v : fr.vars) vars_[v].factors.push_back(fi);
    assignFactorGroup(fi);
    markDirty(factors_[fi].group);
    ++res.new_factors;
  }

  // ---- Re-eliminate dirty groups and all their ancestors, in elimination order.
  loc_.resize(vars_.size(), -1);
  mark_.resize(vars_.size(), 0);
  using Item = std::pair<long, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
  // Per-group flags, kept between updates and cleared through the list of the groups set (queued_list_).
  std::vector<char>& queued = queued_;
  std::vector<char>& affected = affected_;
  queued.resize(groups_.size(), 0);
  affected.resize(groups_.size(), 0);
  std::vector<int>& queued_list = queued_list_;
  for (int g : queued_list) queued[g] = affected[g] = 0;  // the previous update's (also if it threw)
  queued_list.clear();
  auto push = [&](int g) {
    if (g < 0 || queued[g]) return;
    queued[g] = 1;
    queued_list.push_back(g);
    heap.push({groups_[g].pos, g});
  };
  // (The heap orders the groups by position: the order in which they are pushed does not matter.)
  for (int g : dirty) {
    if (g >= int(groups_.size())) continue;
    for (int a = g; a >= 0 && !queued[a]; a = groups_[a].parent) push(a);  // old ancestors
  }
  std::vector<int> order;
  while (!heap.empty()) {
    const int g = heap.top().second;
    heap.pop();
    if (groups_[g].dim == 0) continue;
    eliminate(g, res);
    affected[g] = 1;
    order.push_back(g);
    ++res.reeliminated_groups;
    push(groups_[g].parent);  // new ancestors
  }

  // ---- Back-substitution: re-eliminated groups top-down, then wildfire into the untouched subtrees.
  // A group waits in the wildfire stack at most once: each entry carries a ticket, and only the group's newest
  // ticket is live. Queuing a group again (its parent changed again) moves it to the top; solving it, in either
  // pass, retires its entries. A solve reads the separator's current solution, so one solve serves every request
  // made before it. (Without this, the entries of groups asked for again and again piled up under the newer ones:
  // in a full smoother the list grew with the flight, and each update copied it.)
  pending_ticket_.resize(groups_.size(), 0);
  auto queue = [&](std::vector<std::pair<int, uint64_t>>& st, int c) {
    pending_ticket_[c] = ++next_ticket_;
    st.push_back({c, next_ticket_});
  };
  auto live = [&](const std::pair<int, uint64_t>& e) { return pending_ticket_[e.first] == e.second; };
  std::vector<std::pair<int, uint64_t>>& fresh = fresh_wildfire_;  // scratch (its memory reused)
  fresh.clear();
  for (auto it = order.rbegin(); it != order.rend(); ++it) {
    double change = 0.0;
    solveGroup(*it, &change);
    pending_ticket_[*it] = 0;
    ++res.backsubstituted_groups;
    if (change > params_.wildfire_threshold)
      for (int c : groups_[*it].children)
        if (!affected[c]) queue(fresh, c);
  }
  // Groups left over by the previous updates' budget go under this update's (older first in, newest solved first).
  std::vector<std::pair<int, uint64_t>>& stack = pending_solve_;
  stack.insert(stack.end(), fresh.begin(), fresh.end());
  const size_t budget = params_.backsubstitute_max_groups > 0 ? size_t(params_.backsubstitute_max_groups) : SIZE_MAX;
  size_t wildfire = 0;
  while (!stack.empty()) {
    if (!live(stack.back())) {  // solved, or queued again higher up, since it was queued
      stack.pop_back();
      continue;
    }
    if (wildfire >= budget) break;
    const int g = stack.back().first;
    stack.pop_back();
    pending_ticket_[g] = 0;
    ++wildfire;
    double change = 0.0;
    solveGroup(g, &change);
    ++res.backsubstituted_groups;
    if (change > params_.wildfire_threshold)
      for (int c : groups_[g].children) queue(stack, c);
  }
  // What is left for the next updates: the live entries only (one per group), in their order.
  stack.erase(std::remove_if(stack.begin(), stack.end(), [&](const std::pair<int, uint64_t>& e) { return !live(e); }),
              stack.end());

  if (params_.window_groups > 0) {
    const size_t most = params_.marginalize_max_groups > 0 ? size_t(params_.marginalize_max_groups) : SIZE_MAX;
    for (size_t n = 0; n < most && live_order_.size() > size_t(params_.window_groups); ++n) marginalizeOldest(res);
  }
  // The cached linearisations of the factors of a group this deep are dropped: it is rarely re-eliminated (only a
  // relinearisation past the deep threshold or a late measurement reaches it), and re-linearising at the same
  // point gives the same numbers. One group per update, so each is visited once (a third of a node's memory).
  const size_t keep_cached = size_t(cacheDepth());
  if (live_order_.size() > keep_cached)
    for (int fi : groups_[live_order_[live_order_.size() - 1 - keep_cached]].factors) {
      FactorRec& fr = factors_[fi];
      fr.lin_valid = false;
      fr.A = std::vector<MatX>();
      fr.b = VecX();
    }
  // Deeper still, the frontal factor (L, Kt, y) goes too: only the back-substitution and covariances use it, and
  // they form it again from the factors and the children's update matrices.
  if (live_order_.size() > size_t(frontalDepth())) dropFrontal(live_order_[live_order_.size() - 1 - size_t(frontalDepth())]);

  if (res.status == UpdateStatus::kOk && res.damped_groups > 0) res.status = UpdateStatus::kDamped;
  res.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

namespace {
// A slot of v: a freed one if there is any (bounded mode), else a new one at the end.
template <class T>
int takeSlot(std::deque<T>& v, std::vector<int>& free) {
  if (free.empty()) {
    v.emplace_back();
    return int(v.size()) - 1;
  }
  const int i = free.back();
  free.pop_back();
  return i;
}
}  // namespace

int IncrementalSmoother::newVarSlot() { return takeSlot(vars_, free_vars_); }
int IncrementalSmoother::newFactorSlot() { return takeSlot(factors_, free_factors_); }
int IncrementalSmoother::newGroupSlot() { return takeSlot(groups_, free_groups_); }

long IncrementalSmoother::cacheDepth() const {
  const long depth = 2L * std::max(params_.relinearize_max_depth, 30);
  // A window's groups all keep theirs: a re-elimination of the whole window (a root variable relinearised) then
  // linearises only what moved, instead of every factor of the groups deeper than this.
  return params_.window_groups > 0 ? std::max<long>(depth, params_.window_groups + 1L) : depth;
}
long IncrementalSmoother::frontalDepth() const { return 4L * cacheDepth(); }

void IncrementalSmoother::marginalizeOldest(UpdateResult& res) {
  const int g = live_order_.front();
  live_order_.pop_front();
  Group& G = groups_[g];
  // Everything older is gone, so no group has G as its parent any more.
  if (!G.children.empty()) throw std::logic_error("IncrementalSmoother: the oldest group is not a leaf");
  // Its estimate from the current factorisation (the wildfire may not have reached it), handed out.
  double change = 0.0;
  solveGroup(g, &change);
  for (int v : G.vars) {
    Variable x = lin_.at(vars_[v].key);
    x.retract(vars_[v].delta.data());
    marginalized_.push_back({vars_[v].key, x});
  }
  // Its update matrix, the marginal of everything eliminated so far on its separator (at the separator's current
  // linearisation point: a relinearised separator variable would have re-eliminated G), becomes a factor of the
  // parent. The parent's factorisation already holds exactly that contribution, so it stays valid as it is.
  if (G.parent >= 0) {
    auto& siblings = groups_[G.parent].children;
    siblings.erase(std::remove(siblings.begin(), siblings.end(), g), siblings.end());
    if (G.sep_dim > 0 && G.eliminated) {
      std::vector<Key> keys;
      std::vector<Variable> x0;
      for (int v : G.sep) {
        keys.push_back(vars_[v].key);
        x0.push_back(lin_.at(vars_[v].key));
      }
      const MatX H = unpackSymmetric(G.U, G.sep_dim);
      auto mf = std::make_shared<MarginalFactor>(keys, x0, H, G.u);
      if (mf->residualDim() > 0) {
        const int fi = newFactorSlot();
        FactorRec& fr = factors_[fi];
        fr = FactorRec();
        fr.f = mf;
        fr.vars = G.sep;
        fr.group = G.parent;
        fr.lin_valid = true;
        fr.root_epoch = root_epoch_;  // (linear: the same at any point)
        fr.b = mf->offset();
        int o = 0;
        for (int v : fr.vars) {
          fr.A.push_back(mf->jacobian().middleCols(o, vars_[v].dim));
          o += vars_[v].dim;
          vars_[v].factors.push_back(fi);
        }
        groups_[G.parent].factors.push_back(fi);
      }
    }
  }
  // Free its factors (and their entries in the lists of the variables that stay), then its variables.
  for (int fi : G.factors) {
    for (int v : factors_[fi].vars) {
      if (vars_[v].group == g) continue;
      auto& fl = vars_[v].factors;
      fl.erase(std::remove(fl.begin(), fl.end(), fi), fl.end());
    }
    factors_[fi] = FactorRec();
    free_factors_.push_back(fi);
  }
  for (int v : G.vars) {
    var_index_.erase(vars_[v].key);
    lin_.erase(vars_[v].key);
    vars_[v] = Var();
    free_vars_.push_back(v);
  }
  candidates_.erase(std::remove_if(candidates_.begin(), candidates_.end(), [&](int v) { return vars_[v].group < 0; }),
                    candidates_.end());
  if (size_t(g) < pending_ticket_.size()) pending_ticket_[g] = 0;  // its wildfire entry, if any, is dropped unsolved
  G = Group();
  free_groups_.push_back(g);
  ++res.marginalized_groups;
}

// F and rhs of group g's frontal matrix over [its variables | sep]: its factors' linearisations (cached, unless
// the group is deep) and its children's update matrices.
void IncrementalSmoother::assemble(int g, const std::vector<int>& sep, MatX& F, VecX& rhs) const {
  const Group& G = groups_[g];
  // Local layout [frontal vars | separator vars]: (variable, offset), a handful of entries. The small lists here
  // are per-thread scratch (a const path, e.g. a covariance, may run on another thread): no allocation per call.
  thread_local std::vector<std::pair<int, int>> layout;
  thread_local std::vector<int> o;
  thread_local std::vector<std::pair<int, int>> map;  // (child offset, local offset) per variable
  layout.clear();
  int n = 0;
  for (int v : G.vars) {
    layout.push_back({v, n});
    n += vars_[v].dim;
  }
  for (int v : sep) {
    layout.push_back({v, n});
    n += vars_[v].dim;
  }
  const auto off = [&](int v) {
    for (const auto& p : layout)
      if (p.first == v) return p.second;
    throw std::logic_error("IncrementalSmoother: a variable outside the frontal matrix");
  };
  const bool keep_cache = g == 0 || next_pos_ - G.pos <= cacheDepth();  // deep: not kept (see update())
  // F = sum_f A_f^T A_f over the group's factors, block by block and lower blocks only (only lower triangles
  // of F and of the children's update matrices are kept valid). The blocks are small (3..9 x 3..6): coefficient-
  // based (lazy) products avoid the blocking overhead of the general matrix product.
  F.setZero(n, n);
  rhs.setZero(n);
  for (int fi : G.factors) {
    const FactorRec& fr = factors_[fi];
    if (!fr.lin_valid) linearizeFactor(fr);
    const std::vector<MatX>& A = fr.A;
    o.resize(fr.vars.size());
    for (size_t i = 0; i < fr.vars.size(); ++i) o[i] = off(fr.vars[i]);
    // The linearisation is at lin_; the right-hand side is for the delta relative to lin_.
    if (fr.b.size() == 1) {
      // A scalar residual (a range, a height): each block is an outer product of two rows (the same products as
      // below, without a dot product of length one per coefficient).
      for (size_t i = 0; i < fr.vars.size(); ++i) {
        rhs.segment(o[i], A[i].cols()).noalias() -= A[i].row(0).transpose() * fr.b[0];
        for (size_t j = 0; j < fr.vars.size(); ++j) {
          if (o[i] < o[j]) continue;
          F.block(o[i], o[j], A[i].cols(), A[j].cols()).noalias() += A[i].row(0).transpose() * A[j].row(0);
        }
      }
    } else {
      for (size_t i = 0; i < fr.vars.size(); ++i) {
        rhs.segment(o[i], A[i].cols()).noalias() -= A[i].transpose().lazyProduct(fr.b);
        for (size_t j = 0; j < fr.vars.size(); ++j) {
          if (o[i] < o[j]) continue;
          F.block(o[i], o[j], A[i].cols(), A[j].cols()).noalias() += A[i].transpose().lazyProduct(A[j]);
        }
      }
    }
    if (!keep_cache) {
      fr.lin_valid = false;
      fr.A = std::vector<MatX>();
      fr.b = VecX();
    }
  }

  for (int c : G.children) {
    const Group& C = groups_[c];
    // Scatter the child's update matrix (its separator variables are all in this frontal matrix, in the same
    // relative order, so its lower triangle lands in F's lower triangle).
    map.clear();
    int oc = 0;
    for (int v : C.sep) {
      map.push_back({oc, off(v)});
      oc += vars_[v].dim;
    }
    // C.U is packed (lower triangle by rows): entry (r, c), r >= c, at r (r + 1) / 2 + c.
    for (size_t i = 0; i < C.sep.size(); ++i) {
      const int di = vars_[C.sep[i]].dim;
      rhs.segment(map[i].second, di) += C.u.segment(map[i].first, di);
      for (size_t j = 0; j <= i; ++j) {
        const int dj = vars_[C.sep[j]].dim;
        for (int r = 0; r < di; ++r) {
          const long cr = map[i].first + r;
          const double* row = C.U.data() + cr * (cr + 1) / 2 + map[j].first;
          const int cmax = j == i ? r + 1 : dj;  // a diagonal block: its lower triangle
          double* out = &F(map[i].second + r, map[j].second);
          for (int c = 0; c < cmax; ++c) out[long(c) * F.rows()] += row[c];
        }
      }
    }
  }
}

// Partial Cholesky of the frontal block (d x d of F), damped if it is not numerically positive definite, then
// Kt = L^-1 F_gS and y = L^-1 rhs_g. Returns 0 (as is), 1 (damped) or 2 (not factorisable even with damping).
int IncrementalSmoother::factorize(const MatX& F, const VecX& rhs, int d, MatX& L, MatX& Kt, VecX& y) const {
  const int s = int(F.rows()) - d;
  L.resize(d, d);
  int status = 0;
  bool ok = choleskyLower(F, d, 0.0, L);
  if (!ok) {
    const double scale = std::max(1e-300, F.topLeftCorner(d, d).diagonal().cwiseAbs().maxCoeff());
    double lambda = params_.damping_initial;
    for (int t = 0; t < params_.damping_max_tries && !ok; ++t, lambda *= 100.0) ok = choleskyLower(F, d, lambda * scale, L);
    status = 1;
    if (!ok) {
      status = 2;
      L = MatX::Identity(d, d) * std::sqrt(scale);
    }
  }
  // Kt = L^-1 F_gS (F_gS = F_Sg^T, from the valid lower-left block), y = L^-1 rhs_g: forward substitution row by row.
  Kt = F.bottomLeftCorner(s, d).transpose();
  y = rhs.head(d);
  // (A group without separator, the root, has an empty Kt: no row of it is formed, an empty block has no data.)
  for (int i = 0; i < d; ++i) {
    if (i > 0) {
      if (s > 0) Kt.row(i).noalias() -= L.row(i).head(i) * Kt.topRows(i);
      y[i] -= L.row(i).head(i).dot(y.head(i));
    }
    const double inv = 1.0 / L(i, i);
    if (s > 0) Kt.row(i) *= inv;
    y[i] *= inv;
  }
  return status;
}

void IncrementalSmoother::frontalOf(int g, VecX* L, MatX* Kt, VecX* y) const {
  const Group& G = groups_[g];
  if (G.factored) {
    *L = G.L;
    *Kt = G.Kt;
    *y = G.y;
    return;
  }
  MatX F, Ld;
  VecX rhs;
  assemble(g, G.sep, F, rhs);
  factorize(F, rhs, G.dim, Ld, *Kt, *y);
  packLower(Ld, *L);
}

void IncrementalSmoother::dropFrontal(int g) {
  Group& G = groups_[g];
  refine_kept_bytes_ -= G.refine_bytes;
  G.refine_bytes = 0;
  if (g == 0 || !G.factored) return;
  G.L = VecX();
  G.Kt = MatX();
  G.y = VecX();
  G.factored = false;
}

void IncrementalSmoother::eliminate(int g, UpdateResult& res) {
  Group& G = groups_[g];
  // Separator: variables of this group's factors and of the children's separators, minus the frontal ones.
  ++stamp_;
  for (int v : G.vars) mark_[v] = stamp_;
  std::vector<int>& sep = sep_;  // scratch, copied into G.sep below (its memory reused)
  sep.clear();
  auto add = [&](int v) {
    if (mark_[v] != stamp_) {
      mark_[v] = stamp_;
      sep.push_back(v);
    }
  };
  for (int fi : G.factors)
    for (int v : factors_[fi].vars) add(v);
  for (int c : G.children)
    for (int v : groups_[c].sep) add(v);
  std::sort(sep.begin(), sep.end(), [&](int a, int b) { return before(a, b); });

  MatX& F = F_;
  VecX& rhs = rhs_;
  assemble(g, sep, F, rhs);
  const int d = G.dim, s = int(F.rows()) - d;
  MatX& L = Ls_;  // formed here, kept packed in G.L
  const int status = factorize(F, rhs, d, L, G.Kt, G.y);
  if (status > 0) {
    ++res.damped_groups;
    if (status == 2) {
      res.status = UpdateStatus::kFailed;
      res.message = "frontal block of group " + std::to_string(g) + " not factorisable even with damping";
    } else if (res.message.empty()) {
      res.message = "damped a near-singular frontal block (group " + std::to_string(g) + ")";
    }
  }
  packLower(L, G.L);
  G.factored = true;
  // U = F_SS - Kt^T Kt (lower triangle only), u = rhs_S - Kt^T y.
  // (Formed in the scratch Us_, kept packed: half the memory of the square, the largest block a group holds.)
  Us_ = F.bottomRightCorner(s, s);
  for (int b = 0; b < s; ++b) Us_.col(b).tail(s - b).noalias() -= G.Kt.rightCols(s - b).transpose() * G.Kt.col(b);
  packLower(Us_, G.U);
  G.u = rhs.tail(s);
  G.u.noalias() -= G.Kt.transpose() * G.y;

  // Re-link in the elimination tree.
  const int new_parent = sep.empty() ? -1 : vars_[sep.front()].group;
  if (G.parent != new_parent) {
    if (G.parent >= 0) {
      auto& ch = groups_[G.parent].children;
      ch.erase(std::remove(ch.begin(), ch.end(), g), ch.end());
    }
    if (new_parent >= 0) groups_[new_parent].children.push_back(g);
    G.parent = new_parent;
  }
  G.sep.assign(sep.begin(), sep.end());
  G.sep_dim = s;
  G.eliminated = true;
  if (g != 0 && next_pos_ - G.pos > frontalDepth()) {
    // A refinement solves every group right after this elimination: within its budget, the frontal factor stays
    // until then instead of being formed again.
    const size_t bytes = sizeof(double) * size_t(G.L.size() + G.Kt.size() + G.y.size());
    const double budget = params_.refine_frontal_budget_mb * 1024.0 * 1024.0;
    if (refining_ && double(refine_kept_bytes_ - G.refine_bytes + bytes) <= budget) {
      refine_kept_bytes_ = refine_kept_bytes_ - G.refine_bytes + bytes;
      G.refine_bytes = bytes;
    } else {
      dropFrontal(g);
    }
  }
}

void IncrementalSmoother::solveGroup(int g, double* max_change) {
  const Group& G = groups_[g];
  if (!G.eliminated) return;
  // A deep group keeps no frontal factor: formed again for the solve (the same numbers: same factors, same point).
  VecX Lt, yt;
  MatX Ktt;
  if (!G.factored) frontalOf(g, &Lt, &Ktt, &yt);
  const VecX& Lp = G.factored ? G.L : Lt;
  const MatX& Kt = G.factored ? G.Kt : Ktt;
  VecX& rhs = solve_rhs_;  // scratch (its memory reused)
  rhs = G.factored ? G.y : yt;
  if (G.sep_dim > 0) {
    VecX& ds = solve_ds_;
    ds.resize(G.sep_dim);
    int o = 0;
    for (int v : G.sep) {
      ds.segment(o, vars_[v].dim) = vars_[v].delta;
      o += vars_[v].dim;
    }
    rhs.noalias() -= Kt * ds;
  }
  // L^T x = rhs, bottom-up (L packed by rows: L(r, c) at r (r + 1) / 2 + c).
  for (long i = G.dim - 1; i >= 0; --i) {
    double v = rhs[i];
    for (long r = i + 1; r < G.dim; ++r) v -= Lp[r * (r + 1) / 2 + i] * rhs[r];
    rhs[i] = v / Lp[i * (i + 1) / 2 + i];
  }
  double change = 0.0;
  int o = 0;
  for (int v : G.vars) {
    Var& var = vars_[v];
    const auto nd = rhs.segment(o, var.dim);
    const double c = (nd - var.delta).lpNorm<Eigen::Infinity>();
    change = std::max(change, c);
    if (c > 0.0) {
      var.delta = nd;
      if (!var.candidate) {
        var.candidate = true;
        candidates_.push_back(v);
      }
    }
    o += var.dim;
  }
  *max_change = change;
}

std::vector<Key> IncrementalSmoother::pendingSolves() const {
  std::vector<Key> out;
  for (auto it = pending_solve_.rbegin(); it != pending_solve_.rend(); ++it)
    if (size_t(it->first) < pending_ticket_.size() && pending_ticket_[it->first] == it->second)
      out.push_back(vars_[groups_[it->first].vars.front()].key);
  return out;
}

void IncrementalSmoother::backsubstituteAll() {
  std::vector<int> idx(groups_.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = int(i);
  std::sort(idx.begin(), idx.end(), [&](int a, int b) { return groups_[a].pos > groups_[b].pos; });
  pending_solve_.clear();
  std::fill(pending_ticket_.begin(), pending_ticket_.end(), 0);
  double c;
  for (int g : idx) solveGroup(g, &c);
}

double IncrementalSmoother::cost() const { return totalError(factors(), estimate()); }

int IncrementalSmoother::refine(int max_iterations, double threshold, double relative_cost_tolerance) {
  if (relative_cost_tolerance < 0.0) relative_cost_tolerance = params_.refine_cost_tolerance;
  const SmootherParams saved = params_;
  params_.relinearize_threshold = threshold;
  params_.relinearize_skip = 1;
  params_.relinearize_max_depth = 0;  // the refinement ignores the per-update budget
  params_.relinearize_max_reach = 0;
  params_.backsubstitute_max_groups = 0;
  int it = 0;
  refining_ = true;
  backsubstituteAll();
  double before = relative_cost_tolerance > 0.0 ? cost() : 0.0;
  while (it < max_iterations) {
    // Every variable is a candidate for relinearisation in a refinement step.
    for (size_t v = 0; v < vars_.size(); ++v)
      if (!vars_[v].candidate && vars_[v].group >= 0) {
        vars_[v].candidate = true;
        candidates_.push_back(int(v));
      }
    const UpdateResult r = update({}, Values());
    backsubstituteAll();
    if (r.relinearized_variables == 0) break;
    ++it;
    if (relative_cost_tolerance > 0.0) {
      // Converged when an iteration lowers the cost by less than the tolerance, relatively (the stopping rule of
      // GTSAM's NonlinearOptimizerParams::relativeErrorTol; its default, 1e-5, is the UWB settings').
      const double after = cost();
      const bool converged = !(before - after > relative_cost_tolerance * before);
      before = after;
      if (converged) break;
    }
  }
  // The deep groups' frontal factors go again, as after an update.
  refining_ = false;
  for (size_t g = 0; g < groups_.size(); ++g)
    if (groups_[g].refine_bytes > 0) dropFrontal(int(g));
  refine_kept_bytes_ = 0;
  params_ = saved;
  return it;
}

Values IncrementalSmoother::estimate() const {
  Values out = lin_;
  for (const Var& v : vars_)
    if (v.group >= 0) out.at(v.key).retract(v.delta.data());
  return out;
}

Variable IncrementalSmoother::estimate(Key k) const {
  const Var& v = vars_.at(var_index_.at(k));
  Variable x = lin_.at(k);
  x.retract(v.delta.data());
  return x;
}

FactorList IncrementalSmoother::factors() const {
  FactorList out;
  out.reserve(factors_.size());
  for (const auto& f : factors_)
    if (f.f) out.push_back(f.f);
  return out;
}

// Joint covariance of a set of variables from the factorisation. For group g with conditional
// L^T d_g = y - Kt d_S, d_g = -A d_S + e with A = L^-T Kt and Cov(e) = (L L^T)^-1, so
//   Cov(g) = A Cov(S) A^T + (L L^T)^-1,  Cov(g, W) = -A Cov(S, W) for any W above g.
// Step i takes the earliest group g_i of its set R_i and leaves R_{i+1} = (R_i outside g_i) + g_i's separator, up
// to the root; Cov(R_i) then follows from Cov(R_{i+1}) on the way back. A loop, not a recursion: the path from a
// long-lived variable (a station, a constant bias) to the root can be as long as the trajectory.
MatX IncrementalSmoother::jointCovarianceOfVars(const std::vector<int>& req) const {
  std::vector<std::vector<int>> sets{req};
  std::vector<int> group_of;
  while (!sets.back().empty()) {
    const std::vector<int>& R = sets.back();
    int g = vars_[R[0]].group;
    for (int v : R)
      if (groups_[vars_[v].group].pos < groups_[g].pos) g = vars_[v].group;
    const Group& G = groups_[g];
    if (!G.eliminated) throw std::logic_error("jointMarginalCovariance: variable not eliminated yet");
    std::vector<int> W;
    std::set<int> inW;
    for (int v : R)
      if (vars_[v].group != g && inW.insert(v).second) W.push_back(v);
    for (int v : G.sep)
      if (inW.insert(v).second) W.push_back(v);
    group_of.push_back(g);
    sets.push_back(std::move(W));
  }
  MatX cov;  // Cov(R_{i+1}), empty at the root
  for (size_t i = group_of.size(); i-- > 0;) cov = conditionalCovariance(sets[i], group_of[i], sets[i + 1], cov);
  return cov;
}

// Cov(R) from Cov(W) (W = R outside group g, plus g's separator, in that order), by the relations above.
MatX IncrementalSmoother::conditionalCovariance(const std::vector<int>& req, int g, const std::vector<int>& W,
                                                const MatX& covW) const {
  const Group& G = groups_[g];
  // Offsets in W.
  std::unordered_map<int, int> offW;
  int o = 0;
  for (int v : W) {
    offW[v] = o;
    o += vars_[v].dim;
  }
  const int nW = o;
  // Selection of the separator rows in W.
  VecX Lp, y;
  MatX Kt;
  frontalOf(g, &Lp, &Kt, &y);
  const MatX Lg = unpackLower(Lp, G.dim);
  MatX A = MatX::Zero(G.dim, nW);
  if (G.sep_dim > 0) {
    MatX At = MatX::Zero(G.dim, nW);
    int os = 0;
    for (int v : G.sep) {
      At.middleCols(offW[v], vars_[v].dim) = Kt.middleCols(os, vars_[v].dim);
      os += vars_[v].dim;
    }
    A = Lg.triangularView<Eigen::Lower>().transpose().solve(At);
  }
  MatX Linv = MatX::Identity(G.dim, G.dim);
  Lg.triangularView<Eigen::Lower>().solveInPlace(Linv);
  const MatX covG = A * covW * A.transpose() + Linv.transpose() * Linv;
  const MatX covGW = -A * covW;
  // Assemble the full joint over [g vars, W], then pick the requested variables in order.
  const int nG = G.dim;
  MatX full(nG + nW, nG + nW);
  full.topLeftCorner(nG, nG) = covG;
  full.topRightCorner(nG, nW) = covGW;
  full.bottomLeftCorner(nW, nG) = covGW.transpose();
  full.bottomRightCorner(nW, nW) = covW;
  std::unordered_map<int, int> offFull;
  int og = 0;
  for (int v : G.vars) {
    offFull[v] = og;
    og += vars_[v].dim;
  }
  for (int v : W) offFull[v] = nG + offW[v];
  int n = 0;
  for (int v : req) n += vars_[v].dim;
  MatX out(n, n);
  int oi = 0;
  for (int vi : req) {
    int oj = 0;
    for (int vj : req) {
      out.block(oi, oj, vars_[vi].dim, vars_[vj].dim) = full.block(offFull[vi], offFull[vj], vars_[vi].dim, vars_[vj].dim);
      oj += vars_[vj].dim;
    }
    oi += vars_[vi].dim;
  }
  return out;
}

MatX IncrementalSmoother::jointMarginalCovariance(const std::vector<Key>& keys) const {
  std::vector<int> req;
  for (Key k : keys) {
    const int* vi = var_index_.find(k);
    if (!vi) throw std::out_of_range("jointMarginalCovariance: no variable " + keyToString(k));
    req.push_back(*vi);
  }
  return jointCovarianceOfVars(req);
}

std::map<std::string, size_t> IncrementalSmoother::memoryBytes() const {
  const auto m = [](const auto& x) { return size_t(x.size()) * sizeof(double); };
  size_t groups = 0, cache = 0, factors = 0, vars = 0;
  for (const Group& g : groups_)
    groups += sizeof(Group) + m(g.L) + m(g.Kt) + m(g.y) + m(g.U) + m(g.u) +
              sizeof(int) * (g.vars.size() + g.factors.size() + g.sep.size() + g.children.size());
  for (const FactorRec& f : factors_) {
    factors += sizeof(FactorRec) + sizeof(int) * f.vars.size();
    if (f.f) factors += sizeof(Factor) + m(f.f->sqrtInformation()) + sizeof(Key) * f.f->keys().size();
    cache += m(f.b);
    for (const auto& a : f.A) cache += m(a) + sizeof(MatX);
  }
  for (const Var& v : vars_) vars += sizeof(Var) + m(v.delta) + sizeof(int) * v.factors.size();
  vars += lin_.size() * (sizeof(Key) + sizeof(Variable) + 2 * sizeof(void*)) + var_index_.size() * 32;
  return {{"groups", groups}, {"factor_cache", cache}, {"factors", factors}, {"variables", vars}};
}

MatX IncrementalSmoother::marginalCovariance(Key k) const { return jointMarginalCovariance({k}); }

}  // namespace backend
}  // namespace til
