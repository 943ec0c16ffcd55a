// scrubplan/curve/detail/banded.hpp — a banded LU factorization, with or without partial pivoting.
//
// Used by the global interpolation (curve/interpolation.hpp) to solve the collocation system in
// O(n·kl·(kl+ku)) time and O(n·(2kl+ku+1)) memory; no dense matrix is ever formed. Row i keeps
// columns [i−kl, i+ku+kl] (the extra kl columns hold the fill-in of row exchanges, LAPACK gbtrf
// style).
//
// B-spline collocation matrices whose parameters satisfy Schoenberg–Whitney are totally positive,
// and Gaussian elimination without pivoting is stable for them (de Boor & Pinkus 1977); that is
// the fast path. factorize(false) still watches for tiny pivots and element growth and reports
// failure, so that the caller can refactorize with pivoting.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

#include "scrubplan/error.hpp"

namespace scrubplan::detail {

template <typename Scalar>
class BandedLU {
 public:
  /// An empty factorization: call reset() before use.
  BandedLU() = default;

  /// An n×n matrix with `lower` sub-diagonals and `upper` super-diagonals, all zero.
  BandedLU(Eigen::Index n, int lower, int upper) { reset(n, lower, upper); }

  /// Reshapes to an n×n all-zero matrix, reusing the buffers (no allocation when they are
  /// large enough).
  void reset(Eigen::Index n, int lower, int upper) {
    require(n >= 1 && lower >= 0 && upper >= 0, "BandedLU: bad shape n=", n, " kl=", lower,
            " ku=", upper);
    n_ = n;
    kl_ = lower;
    ku_ = upper;
    width_ = 2 * lower + upper + 1;
    reach_ = 0;
    a_.assign(static_cast<std::size_t>(n) * static_cast<std::size_t>(width_), Scalar(0));
    pivot_.assign(static_cast<std::size_t>(n), 0);
  }

  Eigen::Index size() const { return n_; }

  /// Pointer to the diagonal of row i: row(i)[d] is element (i, i + d), d ∈ [−kl, ku + kl].
  Scalar* row(Eigen::Index i) {
    return a_.data() + static_cast<std::size_t>(i) * static_cast<std::size_t>(width_) +
           static_cast<std::size_t>(kl_);
  }
  const Scalar* row(Eigen::Index i) const {
    return a_.data() + static_cast<std::size_t>(i) * static_cast<std::size_t>(width_) +
           static_cast<std::size_t>(kl_);
  }

  /// Factorizes in place. With `pivoting`, partial pivoting; returns false only for an exactly
  /// singular matrix. Without it, returns false (matrix left undefined) when a pivot is below
  /// 1e-10 of its row's scale or an element grows 1e8-fold — refactorize a fresh copy with
  /// pivoting then.
  bool factorize(bool pivoting = true) {
    const Eigen::Index reach = pivoting ? ku_ + kl_ : ku_;
    Scalar scale = Scalar(0);
    if (!pivoting) {
      for (const Scalar v : a_) {
        scale = std::max(scale, std::abs(v));
      }
    }
    for (Eigen::Index k = 0; k < n_; ++k) {
      const Eigen::Index last = std::min<Eigen::Index>(n_ - 1, k + kl_);
      const Eigen::Index cols = std::min<Eigen::Index>(n_ - 1, k + reach) - k;  // beyond diag
      Eigen::Index p = k;
      if (pivoting) {
        Scalar best = std::abs(row(k)[0]);
        for (Eigen::Index i = k + 1; i <= last; ++i) {
          const Scalar v = std::abs(row(i)[k - i]);
          if (v > best) {
            best = v;
            p = i;
          }
        }
        if (!(best > Scalar(0))) {
          return false;
        }
      }
      pivot_[static_cast<std::size_t>(k)] = p;
      if (p != k) {
        Scalar* rk = row(k);
        Scalar* rp = row(p) + (k - p);
        for (Eigen::Index t = 0; t <= cols; ++t) {
          std::swap(rk[t], rp[t]);
        }
      }
      Scalar* rk = row(k);
      const Scalar piv = rk[0];
      if (!pivoting) {
        Scalar row_scale = Scalar(0);
        for (Eigen::Index t = 0; t <= cols; ++t) {
          row_scale = std::max(row_scale, std::abs(rk[t]));
        }
        if (!(std::abs(piv) > Scalar(1e-10) * row_scale) || row_scale > Scalar(1e8) * scale) {
          return false;
        }
      }
      const Scalar inv = Scalar(1) / piv;
      for (Eigen::Index i = k + 1; i <= last; ++i) {
        Scalar* ri = row(i) + (k - i);  // ri[t] is element (i, k + t)
        if (ri[0] == Scalar(0)) {
          continue;
        }
        const Scalar l = ri[0] * inv;
        ri[0] = l;
        for (Eigen::Index t = 1; t <= cols; ++t) {
          ri[t] -= l * rk[t];
        }
      }
      reach_ = reach;
    }
    return true;
  }

  /// Solves A·X = B in place; `b` is n × m (m right-hand sides, one unknown per row).
  template <typename Derived>
  void solve_in_place(Eigen::MatrixBase<Derived>& b) const {
    const Eigen::Index m = b.cols();
    for (Eigen::Index k = 0; k < n_; ++k) {
      const Eigen::Index p = pivot_[static_cast<std::size_t>(k)];
      if (p != k) {
        b.row(k).swap(b.row(p));
      }
      const Eigen::Index last = std::min<Eigen::Index>(n_ - 1, k + kl_);
      for (Eigen::Index i = k + 1; i <= last; ++i) {
        const Scalar l = row(i)[k - i];
        if (l != Scalar(0)) {
          for (Eigen::Index c = 0; c < m; ++c) {
            b(i, c) -= l * b(k, c);
          }
        }
      }
    }
    for (Eigen::Index k = n_ - 1; k >= 0; --k) {
      const Scalar* rk = row(k);
      const Eigen::Index cols = std::min<Eigen::Index>(n_ - 1, k + reach_) - k;
      const Scalar inv = Scalar(1) / rk[0];
      for (Eigen::Index c = 0; c < m; ++c) {
        Scalar s = b(k, c);
        for (Eigen::Index t = 1; t <= cols; ++t) {
          s -= rk[t] * b(k + t, c);
        }
        b(k, c) = s * inv;
      }
    }
  }

 private:
  Eigen::Index n_ = 0;
  int kl_ = 0;
  int ku_ = 0;
  int width_ = 1;
  Eigen::Index reach_ = 0;
  std::vector<Scalar> a_;
  std::vector<Eigen::Index> pivot_;
};

}  // namespace scrubplan::detail
