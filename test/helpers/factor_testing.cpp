#include "helpers/factor_testing.h"

#include <sstream>

namespace til {
namespace testing {

std::vector<MatX> numericalJacobians(const backend::Factor& f, const backend::Values& x, double h) {
  std::vector<MatX> J;
  const int m = f.residualDim();
  for (backend::Key k : f.keys()) {
    const int d = x.at(k).dim();
    MatX Jk(m, d);
    for (int i = 0; i < d; ++i) {
      VecX e = VecX::Zero(d);
      e[i] = h;
      backend::Values xp = x, xm = x;
      xp.at(k).retract(e.data());
      e[i] = -h;
      xm.at(k).retract(e.data());
      Jk.col(i) = (f.evaluate(xp, nullptr) - f.evaluate(xm, nullptr)) / (2.0 * h);
    }
    J.push_back(Jk);
  }
  return J;
}

::testing::AssertionResult jacobiansMatch(const backend::Factor& f, const backend::Values& x, double tol, double h) {
  std::vector<MatX> Ja;
  f.evaluate(x, &Ja);
  const auto Jn = numericalJacobians(f, x, h);
  if (Ja.size() != Jn.size()) return ::testing::AssertionFailure() << "wrong number of Jacobian blocks";
  for (size_t i = 0; i < Ja.size(); ++i) {
    if (Ja[i].rows() != Jn[i].rows() || Ja[i].cols() != Jn[i].cols())
      return ::testing::AssertionFailure() << "block " << i << " has size " << Ja[i].rows() << "x" << Ja[i].cols()
                                           << ", expected " << Jn[i].rows() << "x" << Jn[i].cols();
    const double err = (Ja[i] - Jn[i]).cwiseAbs().maxCoeff();
    const double scale = std::max(1.0, Jn[i].cwiseAbs().maxCoeff());
    if (err > tol * scale) {
      std::ostringstream os;
      os << "Jacobian block " << i << " (key " << backend::keyToString(f.keys()[i]) << ") differs by " << err
         << " (tol " << tol * scale << ")\nanalytic:\n" << Ja[i] << "\nnumerical:\n" << Jn[i];
      return ::testing::AssertionFailure() << os.str();
    }
  }
  return ::testing::AssertionSuccess();
}

}  // namespace testing
}  // namespace til
