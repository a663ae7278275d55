// Shared test helper: every factor Jacobian is checked against central differences taken on the manifold, i.e.
// by perturbing each tangent coordinate through Variable::retract (the same retraction the solvers use).
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "toa_imu_localization/backend/factor.h"

namespace til {
namespace testing {

/// Numerical Jacobians d r / d tangent(key_i) by central differences with step h.
std::vector<MatX> numericalJacobians(const backend::Factor& f, const backend::Values& x, double h = 1e-6);

/// Compare analytic and numerical Jacobians; relative tolerance on each block
/// (|J - Jnum|_max <= tol * max(1, |Jnum|_max)). Returns a gtest assertion result naming the worst block.
::testing::AssertionResult jacobiansMatch(const backend::Factor& f, const backend::Values& x, double tol = 1e-6,
                                          double h = 1e-6);

}  // namespace testing
}  // namespace til
