#include "toa_imu_localization/backend/batch_solver.h"

#include <Eigen/CholmodSupport>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <unordered_map>

namespace til {
namespace backend {

double totalError(const FactorList& factors, const Values& values) {
  double e = 0.0;
  for (const auto& f : factors) e += f->error(values);
  return e;
}

namespace {

struct Layout {
  std::unordered_map<Key, int> offset;
  std::unordered_map<Key, int> dim;
  int n = 0;
};

Layout makeLayout(const FactorList& factors, const Values& values) {
  Layout L;
  std::vector<Key> keys = values.keys();
  std::sort(keys.begin(), keys.end());
  for (Key k : keys) {
    L.offset[k] = L.n;
    L.dim[k] = values.at(k).dim();
    L.n += L.dim[k];
  }
  return L;
}

// Assemble the lower triangle of H = A^T A and g = A^T b; returns the cost.
double assemble(const FactorList& factors, const Values& values, const Layout& L,
                std::vector<Eigen::Triplet<double>>& trip, VecX& g) {
  trip.clear();
  g.setZero(L.n);
  double cost = 0.0;
  VecX b;
  std::vector<MatX> A;
  for (const auto& f : factors) {
    cost += f->linearize(values, b, A);
    const auto& keys = f->keys();
    for (size_t i = 0; i < keys.size(); ++i) {
      const int oi = L.offset.at(keys[i]);
      g.segment(oi, A[i].cols()).noalias() += A[i].transpose() * b;
      for (size_t j = 0; j < keys.size(); ++j) {
        const int oj = L.offset.at(keys[j]);
        if (oi < oj) continue;  // lower triangle: row block >= column block
        const MatX Hij = A[i].transpose() * A[j];
        for (int c = 0; c < Hij.cols(); ++c)
          for (int r = 0; r < Hij.rows(); ++r)
            if (oi != oj || r >= c) trip.emplace_back(oi + r, oj + c, Hij(r, c));
      }
    }
  }
  return cost;
}

}  // namespace

BatchResult optimizeBatch(const FactorList& factors, Values& values, const BatchParams& p) {
  const auto t0 = std::chrono::steady_clock::now();
  BatchResult res;
  const Layout L = makeLayout(factors, values);
  if (L.n == 0 || factors.empty()) {
    res.status = "empty";
    return res;
  }
  std::vector<Eigen::Triplet<double>> trip;
  VecX g;
  Eigen::SparseMatrix<double> H(L.n, L.n), Hd;
  Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>, Eigen::Lower> chol;
  bool analyzed = false;
  double lambda = p.lambda_initial;
  double cost = assemble(factors, values, L, trip, g);
  res.initial_error = cost;
  std::vector<Key> keys = values.keys();

  for (int it = 0; it < p.max_iterations; ++it) {
    res.iterations = it + 1;
    H.setFromTriplets(trip.begin(), trip.end());
    VecX D = H.diagonal().cwiseMax(p.min_diagonal).cwiseMin(p.max_diagonal);
    bool accepted = false;
    while (!accepted) {
      Hd = H;
      for (int i = 0; i < L.n; ++i) Hd.coeffRef(i, i) += lambda * D[i];
      if (!analyzed) {
        chol.analyzePattern(Hd);
        analyzed = true;
      }
      chol.factorize(Hd);
      ++res.factorizations;
      if (chol.info() != Eigen::Success) {
        lambda *= p.lambda_factor;
        if (lambda > p.lambda_max) break;
        continue;
      }
      const VecX dx = chol.solve(-g);
      Values trial = values;
      for (Key k : keys) trial.at(k).retract(dx.data() + L.offset.at(k));
      const double new_cost = totalError(factors, trial);
      if (std::isfinite(new_cost) && new_cost <= cost) {
        const double decrease = cost - new_cost;
        values = trial;
        accepted = true;
        lambda = std::max(lambda / p.lambda_factor, 1e-12);
        const bool small = decrease <= p.relative_error_tol * cost || decrease <= p.absolute_error_tol ||
                           dx.lpNorm<Eigen::Infinity>() <= p.delta_tol;
        cost = assemble(factors, values, L, trip, g);
        if (small) {
          res.converged = true;
          res.status = "converged";
        }
      } else {
        lambda *= p.lambda_factor;
        if (lambda > p.lambda_max) break;
      }
    }
    if (!accepted) {
      // No step decreases the cost any more at the largest damping: at a minimum to machine precision.
      res.converged = true;
      res.status = "lambda limit";
      break;
    }
    if (res.converged) break;
  }
  if (res.status.empty()) res.status = "max iterations";
  res.final_error = cost;
  res.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace backend
}  // namespace til
