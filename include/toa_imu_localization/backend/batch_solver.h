/// @file batch_solver.h
/// @brief Batch Levenberg-Marquardt over a whole factor graph: the reference optimum.
///
/// Normal equations (J^T J + lambda D) dx = -J^T b on an Eigen sparse matrix, factorised by CHOLMOD's supernodal
/// Cholesky (SuiteSparse, via Eigen's CholmodSupernodalLLT); the symbolic analysis (fill-reducing ordering,
/// supernode structure) is done once and reused while the sparsity pattern is unchanged. D = diag(J^T J) clamped
/// to [min_diagonal, max_diagonal] (Marquardt's scaling, as GTSAM's LevenbergMarquardtParams::diagonalDamping).
#pragma once

#include <string>

#include "toa_imu_localization/backend/factor.h"

namespace til {
namespace backend {

struct BatchParams {
  int max_iterations = 100;
  double lambda_initial = 1e-5;
  double lambda_factor = 10.0;
  double lambda_max = 1e12;
  double min_diagonal = 1e-6;
  double max_diagonal = 1e32;
  double relative_error_tol = 1e-12;  ///< stop when the cost decreases by less than this fraction
  double absolute_error_tol = 1e-12;  ///< ... or by less than this
  double delta_tol = 1e-10;           ///< ... or when max |dx| is below this
};

struct BatchResult {
  int iterations = 0;
  int factorizations = 0;
  double initial_error = 0.0;
  double final_error = 0.0;
  bool converged = false;
  std::string status;  ///< "converged", "max iterations", "lambda limit", "empty"
  double time_s = 0.0;
};

/// Optimise values in place.
BatchResult optimizeBatch(const FactorList& factors, Values& values, const BatchParams& params = {});

/// Total cost sum_f rho_f.
double totalError(const FactorList& factors, const Values& values);

}  // namespace backend
}  // namespace til
