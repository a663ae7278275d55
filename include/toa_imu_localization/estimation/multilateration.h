/// @file multilateration.h
/// @brief Per-epoch multilateration: the position from the ranges of one TOA epoch alone (no IMU, no memory other
///        than the initial guess), by weighted Gauss-Newton on sum_k ((r_k - ||p - b_k||) / sigma_k)^2 (the
///        related work's method; e.g. Sayed, Tarighat, Khajehnouri, "Network-based wireless location", IEEE SPM
///        2005, and any Gauss-Newton text: delta = (J^T W J)^-1 J^T W r with J_k = (p - b_k)^T / ||p - b_k||).
///        A 3D fix needs ranges to >= 4 distinct stations; an under-determined or ill-conditioned epoch (condition
///        number of J^T W J above the limit, no convergence, residual test failed) is reported as a failure, never
///        as a wrong position.
#pragma once

#include "toa_imu_localization/estimation/epoch_filter.h"

namespace til {
namespace baseline {

struct MultilaterationParams {
  EpochInputParams input;
  int min_stations = 4;            ///< fewer distinct stations: no fix
  int max_iterations = 30;
  double tol_m = 1e-4;             ///< stop when the step is below this [m]
  double max_condition = 1e3;      ///< reject a fix whose normal matrix J^T W J is worse conditioned than this
  double max_chi2_per_dof = 0.0;   ///< reject a fix whose weighted residual sum / (n - 3) exceeds this (0: no test)
  double max_step_m = 5.0;         ///< clamp of one Gauss-Newton step [m] (keeps far initial guesses stable)
  std::vector<std::string> validate() const;
  ParamTable table();
};

struct MultilaterationFix {
  bool ok = false;
  std::string reason;       ///< why it failed: too_few_stations, ill_conditioned, not_converged, residual_test
  Vec3 p = Vec3::Zero();
  double condition = 0.0;   ///< of J^T W J at the solution
  double chi2 = 0.0;        ///< weighted residual sum at the solution
  int iterations = 0;
  Mat3 covariance = Mat3::Zero();  ///< (J^T W J)^-1
};

/// Solve one epoch. ranges must refer to stations in bs (by id; others are ignored).
MultilaterationFix multilaterate(const std::vector<RangeMeasurement>& ranges, const std::map<int, Vec3>& bs,
                                 const Vec3& initial_guess, const MultilaterationParams& p);

/// The stream form: one fix per epoch that has ranges; initial guess = previous fix, else the initial position
/// (or the stations' centroid before that). Epochs without a fix produce no output (their reason is counted
/// in rejected() as multilateration_<reason>).
class MultilaterationEstimator : public EpochFilterBase {
 public:
  explicit MultilaterationEstimator(const MultilaterationParams& p);
  std::string name() const override { return "multilateration"; }
  bool hasOrientation() const override { return false; }
  std::map<std::string, double> diagnostics() const override;

 protected:
  void start(const NavState& x0) override;
  std::optional<NavState> advance(double t, const std::vector<ImuPiece>& imu,
                                         const std::vector<RangeMeasurement>& ranges, std::string* status) override;

 private:
  MultilaterationParams p_;
  Vec3 guess_ = Vec3::Zero();
  size_t epochs_ = 0, fixes_ = 0;
};

}  // namespace baseline
}  // namespace til
