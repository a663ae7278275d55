/// @file integrity.h
/// @brief Integrity without ground truth: the estimator's own normalised range innovations (z = innovation /
///        its predicted std, estimation/stream_estimator.h RangeInnovation) tell whether its estimate still explains
///        the ranges. For a consistent estimate |z| > 3 has probability 0.27 %; NLOS and multipath add a minority
///        of outliers; an estimate that has drifted off makes most of them outliers at once. The monitor keeps
///        the fraction of outliers (|z| > outlier_z) over the last window_s and a state:
///        - ok: the fraction below degraded_fraction, ranges arriving, no station suspected;
///        - degraded: the fraction at or above degraded_fraction, no ranges for window_s, or one station's
///          measurements outliers in at least station_fraction of the last station_window_s (named);
///        - lost: the fraction at or above lost_fraction for lost_after_s in a row.
///        (The innovation-based consistency test of Bar-Shalom, Li, Kirubarajan, "Estimation with Applications to
///        Tracking and Navigation", 2001, section 5.4, made robust by counting outliers instead of summing z^2.)
#pragma once

#include <deque>
#include <map>
#include <string>
#include <vector>

#include "toa_imu_localization/estimation/stream_estimator.h"

namespace til {
namespace pipeline {

enum class IntegrityState { kOk = 0, kDegraded = 1, kLost = 2 };
const char* toString(IntegrityState s);

struct IntegrityParams {
  double window_s = 1.0;            ///< the outlier fraction is over this window [s]
  double outlier_z = 3.0;           ///< |z| above this: an outlier
  double degraded_fraction = 0.3;   ///< outlier fraction for degraded
  double lost_fraction = 0.7;       ///< outlier fraction for lost, held lost_after_s
  double lost_after_s = 2.0;        ///< [s]
  size_t min_ranges = 5;            ///< fewer innovations in the window: no ranges (degraded after window_s)
  double station_window_s = 3.0;    ///< per-station outlier fraction over this window [s]
  double station_fraction = 0.75;   ///< a station this often an outlier is suspected (degraded, named)
  size_t station_min = 15;          ///< measurements of a station needed to suspect it
  /// Fault exclusion: a station found inconsistent (at the start by the range fix, or suspected in flight while
  /// no other station is out and the others agree with the estimate) is no longer fed to the estimator; its
  /// measurements are compared with the estimate instead, and it is taken back once under a quarter of them over
  /// station_window_s are outliers (StationExclusion, InputSequencer).
  bool exclude_stations = true;
  std::vector<std::string> validate() const;
};

/// One row of integrity.csv: the state after an update.
struct IntegrityRow {
  double t_s = 0.0;
  IntegrityState state = IntegrityState::kOk;
  double statistic = 0.0;  ///< the outlier fraction over the window (NaN: no innovations in it)
};

class IntegrityMonitor {
 public:
  explicit IntegrityMonitor(const IntegrityParams& p = {});
  /// The innovations of one update at t_s; returns the state after it.
  IntegrityState add(double t_s, const std::vector<RangeInnovation>& innovations);
  IntegrityState state() const { return state_; }
  /// Outlier fraction over the window (NaN without innovations in it).
  double statistic() const { return stat_; }
  /// Stations named now: those whose measurements are mostly outliers, and those flagged (flagStations).
  const std::vector<int>& suspects() const { return suspects_; }
  /// Of them, those whose own innovations over station_window_s are mostly outliers (not merely flagged).
  const std::vector<int>& inconsistent() const { return inconsistent_; }
  /// Why the state is not ok (empty when ok).
  const std::string& reason() const { return reason_; }
  /// Outlier fraction over the window of the innovations that do not involve station id (NaN without any): how
  /// consistent the estimate is with the other stations.
  double statisticWithout(int id) const;
  /// Drop a station's innovations from the window (it is left out of the estimator: StationExclusion).
  void forget(int id);
  /// Start over (after a re-initialisation): the window is emptied and the state is ok.
  void clear();
  /// Stations found inconsistent elsewhere (the self-initialisation's range fix): degraded and named until
  /// until_t_s whatever the innovations say, and after it while over a quarter of the station's innovations over
  /// station_window_s are outliers.
  void flagStations(const std::vector<int>& ids, double until_t_s, const std::string& why);

 private:
  struct Entry {
    double t;
    int a, b;
    bool outlier;
  };
  IntegrityParams p_;
  std::deque<Entry> win_;
  IntegrityState state_ = IntegrityState::kOk;
  double stat_ = 0.0, lost_since_ = -1.0, last_range_t_ = -1e300, first_t_ = -1e300, last_t_ = -1e300;
  std::vector<int> suspects_;
  std::vector<int> inconsistent_;
  std::string reason_;
  std::vector<int> flagged_;
  double flagged_until_ = -1e300;
  std::string flagged_why_;
};

/// The stations left out of the estimator (fault exclusion, as a receiver's RAIM/FDE leaves out the satellite it
/// detected: Parkinson and Axelrad 1988), and the test that takes each back: the residuals of its measurements
/// against the estimate it no longer shapes (z = residual / the measurement's sigma, an outlier beyond
/// outlier_z). A station is taken back once it has been out for station_window_s and, over the last
/// station_window_s, at least station_min of its measurements were compared and under a quarter were outliers
/// (the rule under which a flagged station stops being named, IntegrityMonitor::flagStations).
class StationExclusion {
 public:
  explicit StationExclusion(const IntegrityParams& p = {}) : p_(p) {}
  /// Leave the station out from t_s on (again: nothing changes).
  void exclude(int id, double t_s);
  bool excluded(int id) const { return out_.count(id) > 0; }
  /// Whether a measurement involves an excluded station (either end of a TDOA).
  bool involves(const RangeMeasurement& r) const { return excluded(r.bs_id) || (r.ref_bs_id != 0 && excluded(r.ref_bs_id)); }
  /// One compared measurement of an excluded station (z: residual / sigma).
  void addResidual(int id, double t_s, double z);
  /// The stations that pass the test at t_s, taken back (no longer excluded).
  std::vector<int> readmit(double t_s);
  std::vector<int> ids() const;
  bool empty() const { return out_.empty(); }
  void clear() { out_.clear(); }

 private:
  struct Out {
    double since;
    std::deque<std::pair<double, bool>> seen;  // (t, outlier)
  };
  IntegrityParams p_;
  std::map<int, Out> out_;
};

/// What a run's integrity rows add up to (metrics.json "integrity").
struct IntegritySummary {
  std::map<std::string, double> time_s;  ///< seconds in each state (ok, degraded, lost)
  size_t alarms = 0;                     ///< transitions from ok to degraded or lost
  size_t reinitialisations = 0;          ///< restarts from the ranges after lost
  std::string final_state = "ok";
  bool ever_ok = false;
  std::vector<int> suspects;             ///< stations ever suspected
};
/// t_end: the run's last stamp (the last row's state lasts until then).
IntegritySummary summarizeIntegrity(const std::vector<IntegrityRow>& rows, double t_end);

}  // namespace pipeline
}  // namespace til
