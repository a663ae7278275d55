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

// The lower triangle of H = A^T A in compressed columns. Its pattern is built once (the factors and their keys do
// not change between iterations), with the place in H's value array where each column of each factor's block
// begins; an assembly then adds every block straight into those places.
struct Assembler {
  Eigen::SparseMatrix<double> H;
  std::vector<std::vector<std::pair<int, int>>> blocks;  // per factor: the offset and dimension of each key
  std::vector<std::vector<int>> starts;  // per factor, its blocks (i, j) with offset(i) >= offset(j), by column
  std::vector<int> diagonal;             // the place of each diagonal entry

  // Each block (i, j) of factor k with offset(keys[i]) >= offset(keys[j]), in the order assemble() visits them.
  template <typename Visit>
  void forEachBlock(size_t k, Visit visit) const {
    const auto& kd = blocks[k];
    for (size_t i = 0; i < kd.size(); ++i)
      for (size_t j = 0; j < kd.size(); ++j)
        if (kd[i].first >= kd[j].first)  // lower triangle: row block >= column block
          visit(i, j, kd[i].first, kd[j].first, kd[i].second, kd[j].second);
  }

  Assembler(const FactorList& factors, const Layout& L) {
    blocks.resize(factors.size());
    for (size_t k = 0; k < factors.size(); ++k)
      for (const Key key : factors[k]->keys()) blocks[k].push_back({L.offset.at(key), L.dim.at(key)});
    std::vector<Eigen::Triplet<double>> trip;
    for (int i = 0; i < L.n; ++i) trip.emplace_back(i, i, 0.0);
    for (size_t k = 0; k < factors.size(); ++k)
      forEachBlock(k, [&](size_t, size_t, int oi, int oj, int di, int dj) {
        for (int c = 0; c < dj; ++c)
          for (int r = oi == oj ? c : 0; r < di; ++r) trip.emplace_back(oi + r, oj + c, 0.0);
      });
    H.resize(L.n, L.n);
    H.setFromTriplets(trip.begin(), trip.end());
    H.makeCompressed();
    const auto place = [&](int row, int col) {
      const int* b = H.innerIndexPtr() + H.outerIndexPtr()[col];
      const int* e = H.innerIndexPtr() + H.outerIndexPtr()[col + 1];
      return int(std::lower_bound(b, e, row) - H.innerIndexPtr());
    };
    starts.resize(factors.size());
    for (size_t k = 0; k < factors.size(); ++k)
      forEachBlock(k, [&](size_t, size_t, int oi, int oj, int, int dj) {
        for (int c = 0; c < dj; ++c) starts[k].push_back(place(oi == oj ? oi + c : oi, oj + c));
      });
    diagonal.resize(L.n);
    for (int i = 0; i < L.n; ++i) diagonal[i] = place(i, i);
  }

  // H's values and g = A^T b at values; returns the cost.
  double assemble(const FactorList& factors, const Values& values, int n, VecX& g) {
    std::fill(H.valuePtr(), H.valuePtr() + H.nonZeros(), 0.0);
    g.setZero(n);
    double cost = 0.0;
    VecX b;
    std::vector<MatX> A;
    MatX block;
    double* h = H.valuePtr();
    for (size_t k = 0; k < factors.size(); ++k) {
      const Factor& f = *factors[k];
      cost += f.linearize(values, b, A);
      for (size_t i = 0; i < A.size(); ++i)
        g.segment(blocks[k][i].first, A[i].cols()).noalias() += A[i].transpose() * b;
      const int* at = starts[k].data();
      forEachBlock(k, [&](size_t i, size_t j, int oi, int oj, int di, int dj) {
        block.noalias() = A[i].transpose() * A[j];
        for (int c = 0; c < dj; ++c) {
          const int r0 = oi == oj ? c : 0;
          double* dst = h + *at++;
          for (int r = r0; r < di; ++r) *dst++ += block(r, c);
        }
      });
    }
    return cost;
  }
};

}  // namespace

BatchResult optimizeBatch(const FactorList& factors, Values& values, const BatchParams& p) {
  const auto t0 = std::chrono::steady_clock::now();
  BatchResult res;
  const Layout L = makeLayout(factors, values);
  if (L.n == 0 || factors.empty()) {
    res.status = "empty";
    return res;
  }
  Assembler as(factors, L);
  VecX g;
  Eigen::SparseMatrix<double> Hd;
  Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>, Eigen::Lower> chol;
  bool analyzed = false;
  double lambda = p.lambda_initial;
  double cost = as.assemble(factors, values, L.n, g);
  res.initial_error = cost;
  std::vector<Key> keys = values.keys();

  for (int it = 0; it < p.max_iterations; ++it) {
    res.iterations = it + 1;
    VecX D(L.n);
    for (int i = 0; i < L.n; ++i)
      D[i] = std::min(std::max(as.H.valuePtr()[as.diagonal[i]], p.min_diagonal), p.max_diagonal);
    bool accepted = false;
    while (!accepted) {
      Hd = as.H;
      for (int i = 0; i < L.n; ++i) Hd.valuePtr()[as.diagonal[i]] += lambda * D[i];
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
        cost = as.assemble(factors, values, L.n, g);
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
