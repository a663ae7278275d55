/// @file incremental_smoother.h
/// @brief Incremental smoother: by default a full smoother (every variable is kept), yet an update costs what the
///        new information touches, not the length of the trajectory; in the bounded mode a fixed-lag window.
///
/// Design (the ideas of iSAM2, Kaess et al., IJRR 2012, on a multifrontal Cholesky of the normal equations):
///  - Variables live in elimination groups: each update's new variables form one group, appended to the
///    ordering; "root" variables (base stations, anything long-lived) form one group that is always eliminated
///    last. Each factor is eliminated with its earliest group.
///  - Eliminating a group builds a dense frontal matrix from its factors' linearisations and its children's
///    cached update matrices (Schur complements), factorises the frontal block (L), and caches its own update
///    matrix for its parent (the earliest group of its separator). This is a supernodal multifrontal Cholesky
///    with one supernode per group; the elimination tree of a time-ordered chain with root variables last is a
///    path whose top is the newest node.
///  - update() re-eliminates only the groups whose factors changed (new factors, relinearised variables) and
///    their ancestors; every other group's factorisation is reused untouched. New nodes cost O(1) groups.
///  - Fluid relinearisation: a variable is relinearised when its solution delta exceeds relinearize_threshold
///    (max-norm of its tangent); its factors' groups and their ancestors are then re-eliminated.
///  - Partial back-substitution ("wildfire"): the solution is recomputed top-down for re-eliminated groups, and
///    propagates into older groups only while it changes by more than wildfire_threshold.
///  - A per-update budget bounds the worst update: relinearisation only within the newest groups
///    (relinearize_max_depth) and at most backsubstitute_max_groups wildfire groups per update, the remainder
///    carried over. The newest node's solution is always exact for the current factorisation; refine() and
///    backsubstituteAll() ignore the budget, so the final estimate is unchanged. A variable's depth is that of
///    the oldest group among its factors' (what its relinearisation re-eliminates). When an update re-eliminates
///    from deep down anyway (a deep variable past the larger threshold, a late factor), every variable within
///    that reach is relinearised at the normal threshold in the same update: the re-elimination is paid once
///    instead of once per variable as their deltas cross the larger threshold in later updates. In the full
///    smoother no variable reaching older than relinearize_max_reach groups is relinearised online at all.
///  - Root variables of a vector space are relinearised per factor (root_relinearize_per_factor): their factors
///    span the graph, so relinearising one as any variable would re-eliminate every group.
///  - Bounded mode (window_groups > 0, a fixed-lag smoother): after an update, while more than window_groups
///    non-root groups are kept, the oldest one is marginalised. It is a leaf of the elimination tree (everything
///    older is gone), so its cached update matrix is exactly the marginal of all that was eliminated on its
///    separator; that matrix becomes a MarginalFactor (prior_factors.h) of its parent group, whose factorisation
///    stays valid as it is, and the group's variables and factors are freed (their slots reused). Memory and the
///    depth of any re-elimination are then bounded by the window; the marginalised variables' last estimates are
///    handed out once (marginalized()). A window that is over (window_groups raised, or lifted to 0 and set
///    again) comes back over several updates: at most marginalize_max_groups per update.
///  - Ill-conditioned frontal blocks (unobservable directions, first seconds, tight covariances) do not throw:
///    the block is retried with growing diagonal damping and the update reports status kDamped.
#pragma once

#include <climits>
#include <cstdint>
#include <deque>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

#include "toa_imu_localization/backend/factor.h"

namespace til {
namespace backend {

struct SmootherParams {
  double relinearize_threshold = 0.1;   ///< max |delta| (rad or m, per tangent component) before relinearising
  int relinearize_skip = 1;             ///< check for relinearisation every this many updates
  double wildfire_threshold = 1e-3;     ///< back-substitution stops where the delta changes less than this
                                        ///< (iSAM2's default); backsubstituteAll() gives the exact solution
  double damping_initial = 1e-9;        ///< first relative diagonal damping tried on a non-PD frontal block
  int damping_max_tries = 12;           ///< damping grows x100 per try
  /// Per-update work budget, so that no single update re-solves the whole trajectory (defaults measured on
  /// V1_01 with 2-5 BSs: the worst update's work drops 3x or more, the final estimate is unchanged; README):
  int relinearize_max_depth = 30;       ///< variables older than the newest this many groups (0: no limit) are
  double relinearize_deep_factor = 3.0; ///< relinearised only past this times relinearize_threshold
  int relinearize_max_reach = 200;      ///< full smoother: variables reaching older than the newest this many
                                        ///< groups are not relinearised online at all (refine() does; 0: no
                                        ///< limit; in the bounded mode the window bounds the reach)
  int backsubstitute_max_groups = 60;   ///< wildfire groups solved per update (0: no limit); the rest is
                                        ///< carried over to the next updates, newest first, each group once
  /// Root variables of a vector space (floor level, range biases, station positions: not poses) are relinearised
  /// per factor: once one's estimate moves past relinearize_threshold from its last linearisation point, that
  /// estimate becomes the point at which its factors are linearised from then on (new ones, and those linearised
  /// again because another of their variables moved), each written relative to the variable's unchanged
  /// linearisation point (exact for a linear model). Its older factors keep theirs: no update re-eliminates the
  /// whole graph for it. refine() relinearises them as any variable. false: a root variable is relinearised
  /// as any other, which re-eliminates every group (docs/realtime.md, "Root variables per factor and a maximum
  /// reach").
  bool root_relinearize_per_factor = true;
  int window_groups = 0;                ///< bounded mode: non-root groups kept, older ones marginalised (0: every
                                        ///< variable kept, the full smoother)
  /// Bounded mode: groups marginalised per update at most (0: no limit). An update adds one group, so a window
  /// that is over (lifted for a while, e.g. a heading search's hypothesis, or shortened) comes back by this many
  /// less one groups per update instead of in one long update; while it is over, relinearize_max_reach bounds
  /// the relinearisation as in the full smoother. 1 would never shrink it: 0 or >= 2.
  int marginalize_max_groups = 3;
  /// refine(): memory [MB] for the frontal factors of deep groups (which updates do not keep, frontalOf()) kept
  /// from an iteration's elimination to its back-substitution (the oldest first); a deep group beyond it is
  /// factorised twice per iteration. 0: none kept.
  double refine_frontal_budget_mb = 8.0;
  /// refine(): stop once an iteration lowers cost() by less than this, relatively (0: not tested; the iterations
  /// run until nothing moves by the threshold or max_iterations; docs/realtime.md, "The final refinement").
  double refine_cost_tolerance = 0.0;
  std::vector<std::string> validate() const;
};

enum class UpdateStatus {
  kOk,      ///< every frontal block factorised as is
  kDamped,  ///< at least one frontal block needed diagonal damping (near-singular information)
  kFailed,  ///< a block could not be factorised even with damping; the previous solution is kept for it
};
const char* toString(UpdateStatus s);

struct UpdateResult {
  UpdateStatus status = UpdateStatus::kOk;
  std::string message;               ///< why the status is not kOk
  size_t new_factors = 0;
  size_t new_variables = 0;
  size_t relinearized_variables = 0;
  size_t reeliminated_groups = 0;
  size_t backsubstituted_groups = 0;
  size_t damped_groups = 0;
  size_t marginalized_groups = 0;    ///< groups marginalised at the end of the update (bounded mode)
  double time_ms = 0.0;              ///< wall time of the update [ms]
};

class IncrementalSmoother {
 public:
  explicit IncrementalSmoother(const SmootherParams& params = {});

  /// Add factors and the initial guesses of new variables, then re-solve incrementally. Keys listed in
  /// root_keys (new ones) join the root group, eliminated last. Throws std::invalid_argument (and changes
  /// nothing) if a factor uses a key that is neither known nor in new_values, or a new key already exists.
  UpdateResult update(const FactorList& new_factors, const Values& new_values,
                      const std::vector<Key>& root_keys = {});

  /// Current estimate: linearisation point (+) delta.
  Values estimate() const;
  Variable estimate(Key k) const;
  bool exists(Key k) const { return var_index_.count(k) != 0; }
  /// Recompute the whole delta by a full back-substitution (no wildfire cut-off): O(number of groups).
  void backsubstituteAll();
  /// Gauss-Newton refinement with the smoother's own machinery: relinearise every variable whose delta exceeds
  /// threshold, re-eliminate what that touches, back-substitute fully; repeat up to max_iterations times, until
  /// nothing moves, or until an iteration lowers cost() by less than relative_cost_tolerance x cost() (0: not
  /// tested; negative: SmootherParams::refine_cost_tolerance). Used once at the end of a run for the final MAP
  /// estimate. Returns the iterations run.
  int refine(int max_iterations = 10, double threshold = 1e-5, double relative_cost_tolerance = -1.0);
  /// The objective at the current estimate: the sum of every factor's (robust) error, Factor::error.
  double cost() const;

  /// Marginal covariance of one variable in its tangent (Gaussian approximation at the current linearisation).
  MatX marginalCovariance(Key k) const;
  /// Joint marginal covariance of several variables (blocks in the given key order).
  MatX jointMarginalCovariance(const std::vector<Key>& keys) const;

  /// The groups whose wildfire solve the budget left to later updates, the next to be solved first, each by the
  /// key of its first variable (a group waits once, however often it was asked for).
  std::vector<Key> pendingSolves() const;

  /// The variables the last update marginalised (bounded mode), with their estimate then, oldest first.
  const std::vector<std::pair<Key, Variable>>& marginalized() const { return marginalized_; }

  /// Approximate heap bytes of what the smoother holds, by part ("groups": factorisation blocks, "factor_cache":
  /// cached linearisations, "factors": the factor objects, "variables": their records and values), without the
  /// allocator's own overhead. For the memory benchmarks.
  std::map<std::string, size_t> memoryBytes() const;

  const Values& linearizationPoint() const { return lin_; }
  FactorList factors() const;
  size_t numVariables() const { return vars_.size() - free_vars_.size(); }
  size_t numFactors() const { return factors_.size() - free_factors_.size(); }
  size_t numGroups() const { return groups_.size() - free_groups_.size(); }
  const SmootherParams& params() const { return params_; }
  /// New thresholds and budgets from the next update on (runtime reconfiguration). Throws std::invalid_argument
  /// with every problem, and changes nothing, when p is invalid.
  void setParams(const SmootherParams& p);

 private:
  struct Var {
    Key key = 0;
    int dim = 0;
    int group = -1;
    int slot = 0;  // index inside the group's variable list
    VecX delta;
    std::vector<int> factors;
    bool candidate = false;  // delta changed since the last relinearisation check
    long reach_pos = LONG_MAX;  // ordering position of the oldest group among its factors' (relinearisation depth)
  };
  struct Group {
    std::vector<int> vars;
    int dim = 0;
    long pos = 0;  // ordering position; the root group has the largest
    std::vector<int> factors;
    std::vector<int> sep;  // separator variables, in elimination order
    int sep_dim = 0;
    int parent = -1;
    std::vector<int> children;
    VecX L;   // dim x dim lower Cholesky factor of the frontal block, packed by rows
    MatX Kt;  // dim x sep_dim: L^-1 F_gS
    VecX y;   // dim: L^-1 rhs_g
    VecX U;   // sep_dim x sep_dim update matrix for the parent, its lower triangle packed by rows
    VecX u;   // sep_dim
    bool eliminated = false;
    bool factored = false;  // L, Kt, y kept (a deep group drops them: frontalOf() forms them again)
    size_t refine_bytes = 0;  // a deep group's L, Kt, y kept during refine() (refine_frontal_budget_mb)
  };
  struct FactorRec {
    FactorPtr f;
    std::vector<int> vars;
    int group = -1;  // earliest group
    // Cached linearisation at lin_ (valid until one of the factor's variables is relinearised): re-eliminating
    // a group then costs the dense algebra only.
    mutable bool lin_valid = false;  // a cache: filled when a const path (covariance) needs it
    // The epoch of the root variables' linearisation points it is linearised at (root_relinearize_per_factor):
    // the same after its cache is dropped, the current one when it is relinearised.
    uint16_t root_epoch = 0;
    mutable VecX b;
    mutable std::vector<MatX> A;
  };

  /// Whether variable v is relinearised per factor (root_relinearize_per_factor; not within refine()).
  bool perFactorRoot(int v) const;
  /// Linearises factor fr into its cache, the per-factor roots at their points of fr.root_epoch.
  void linearizeFactor(const FactorRec& fr) const;
  bool before(int var_a, int var_b) const;
  void eliminate(int g, UpdateResult& res);
  void assemble(int g, const std::vector<int>& sep, MatX& F, VecX& rhs) const;
  int factorize(const MatX& F, const VecX& rhs, int d, MatX& L, MatX& Kt, VecX& y) const;
  /// Group g's frontal factor (L packed), kept or formed again.
  void frontalOf(int g, VecX* L, MatX* Kt, VecX* y) const;
  void dropFrontal(int g);
  void solveGroup(int g, double* max_change);
  void assignFactorGroup(int fi);
  /// Bounded mode: marginalise the oldest non-root group, a leaf (see the file comment).
  void marginalizeOldest(UpdateResult& res);
  /// Groups this deep (behind the newest) keep no cached linearisations (in the bounded mode, none: the window
  /// bounds that memory already).
  long cacheDepth() const;
  /// Groups this deep keep no frontal factor either.
  long frontalDepth() const;
  int newVarSlot();
  int newFactorSlot();
  int newGroupSlot();
  MatX jointCovarianceOfVars(const std::vector<int>& vars) const;
  MatX conditionalCovariance(const std::vector<int>& req, int g, const std::vector<int>& W, const MatX& covW) const;

  SmootherParams params_;
  Values lin_;
  IncrementalHashMap<Key, int> var_index_;  // (grows without rehashing every variable in one update)
  // Deques: they grow without moving what they hold (a vector's doubling moves every record in one update: tens
  // of milliseconds at a 1 h flight's hundred thousand factors).
  std::deque<Var> vars_;
  std::deque<Group> groups_;  // groups_[0] is the root group
  std::deque<FactorRec> factors_;
  std::vector<int> candidates_;
  // root_relinearize_per_factor: per root variable (index), its linearisation points after lin_'s, each with the
  // epoch from which on it holds; the current epoch (at most 65535: past it, no new point is taken).
  std::unordered_map<int, std::vector<std::pair<uint16_t, Variable>>> root_points_;
  uint16_t root_epoch_ = 0;
  // Wildfire groups left over by the back-substitution budget, each with its ticket: an entry is live while its
  // group's pending_ticket_ is the entry's (0: the group waits for no solve).
  std::vector<std::pair<int, uint64_t>> pending_solve_;
  std::vector<uint64_t> pending_ticket_;
  uint64_t next_ticket_ = 0;
  std::vector<std::pair<int, uint64_t>> fresh_wildfire_;  // scratch: the wildfire entries of the top-down pass
  long next_pos_ = 0;
  size_t update_count_ = 0;
  bool refining_ = false;        // within refine(): deep groups keep their frontal factors within the budget
  size_t refine_kept_bytes_ = 0;  // the sum of the groups' refine_bytes
  // Bounded mode: non-root groups in ordering position (oldest first), freed slots, last marginalised variables.
  std::deque<int> live_order_;
  std::vector<int> free_vars_, free_factors_, free_groups_;
  std::vector<std::pair<Key, Variable>> marginalized_;
  // Scratch (per elimination).
  std::vector<int> loc_, mark_;
  MatX F_, Us_, Ls_;
  VecX rhs_;
  std::vector<int> sep_;
  VecX solve_rhs_, solve_ds_;  // solveGroup's
  // Scratch (per update): the dirty groups, per-group flags (all 0 between updates) and the groups flagged.
  std::vector<int> dirty_, queued_list_, relin_;
  std::vector<char> queued_, affected_;
  int stamp_ = 0;
};

}  // namespace backend
}  // namespace til
