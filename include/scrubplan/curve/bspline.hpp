// scrubplan/curve/bspline.hpp — clamped non-uniform B-spline curves (paper §3.2.1, eq. 1–4).
//
//   p(u) = Σ_j d_j N_{j,k}(u),  u ∈ [u_k, u_{m-k}]                                  (eq. 1)
//   U = [u_0 = … = u_k, u_{k+1}, …, u_{m-k-1}, u_{m-k} = … = u_m]                     (eq. 2)
//   N_{j,0}, N_{j,k} by the Cox–de Boor recursion                                      (eq. 3)
//   p'(u) = Σ_j k (d_j − d_{j−1}) / (u_{j+k} − u_j) N_{j,k−1}(u)                      (eq. 4)
//
// A BSpline is immutable once built: its invariants (degree, clamped and sorted knots, finite
// control points, knot multiplicities) are checked by the constructor, which throws
// scrubplan::Error on violation. Evaluation and derivatives do not allocate (except the
// overloads that return a dynamic matrix, which say so) and are safe to call from several
// threads at once.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "scrubplan/error.hpp"

namespace scrubplan {

/// A clamped B-spline curve of runtime degree in R^Dim.
///
/// @tparam Scalar float or double.
/// @tparam Dim    the dimension of the points (fixed at compile time; 3 for scan lines).
template <typename Scalar_, int Dim_ = 3>
class BSpline {
 public:
  using Scalar = Scalar_;
  static constexpr int Dim = Dim_;
  static_assert(Dim_ >= 1, "BSpline needs a fixed positive dimension");
  using Point = Eigen::Matrix<Scalar, Dim, 1>;
  using ControlPoints = Eigen::Matrix<Scalar, Dim, Eigen::Dynamic>;
  using Knots = std::vector<Scalar>;

  /// The largest supported degree (stack buffers are sized by it).
  static constexpr int kMaxDegree = 15;

  /// Builds a spline and checks its invariants.
  ///
  /// @param degree         k ≥ 1 and ≤ kMaxDegree.
  /// @param knots          m + 1 = n + k + 1 finite non-decreasing values, clamped: the first
  ///                       k + 1 equal and the last k + 1 equal (eq. 2); interior multiplicity ≤ k;
  ///                       u_k < u_{m−k}.
  /// @param control_points Dim × n finite control points d_j, n ≥ k + 1.
  /// @throws scrubplan::Error when any invariant is violated (the message names it).
  BSpline(int degree, Knots knots, ControlPoints control_points)
      : degree_(degree), knots_(std::move(knots)), control_(std::move(control_points)) {
    validate();
    build_span_table();
  }

  /// The storage of a spline, for building splines without allocating (e.g. one fit per scan
  /// line, every frame): take it from a spline that is no longer needed with
  /// `std::move(spline).release_storage()`, refill `knots` and `control_points` (a resize to the
  /// same size, or a vector resize within its capacity, does not allocate) and construct
  /// `BSpline(degree, std::move(storage))`. `span_table` is scratch whose capacity is reused.
  struct Storage {
    Knots knots;
    ControlPoints control_points;
    std::vector<Eigen::Index> span_table;
  };

  /// The same as BSpline(degree, knots, control_points) (same checks, same throws), from a
  /// Storage whose buffers are reused.
  BSpline(int degree, Storage&& storage)
      : degree_(degree),
        knots_(std::move(storage.knots)),
        control_(std::move(storage.control_points)),
        span_table_(std::move(storage.span_table)) {
    validate();
    build_span_table();
  }

  /// Hands out this spline's buffers (see Storage). The spline is left empty: it may only be
  /// destroyed or assigned to afterwards.
  Storage release_storage() && {
    Storage out{std::move(knots_), std::move(control_), std::move(span_table_)};
    knots_.clear();
    control_.resize(Dim, 0);
    span_table_.clear();
    return out;
  }

  int degree() const { return degree_; }
  const Knots& knots() const { return knots_; }
  const ControlPoints& control_points() const { return control_; }
  Eigen::Index num_control_points() const { return control_.cols(); }
  /// First parameter of the domain, u_k.
  Scalar u_min() const { return knots_[static_cast<std::size_t>(degree_)]; }
  /// Last parameter of the domain, u_{m−k}.
  Scalar u_max() const { return knots_[static_cast<std::size_t>(control_.cols())]; }

  /// The span index s with u_s ≤ u < u_{s+1} (the last non-empty span for u = u_max).
  /// @pre u is finite and inside the domain up to round-off (see clamp()).
  /// O(1) on average: a bucket table over the domain gives a first guess, refined by a short
  /// scan (binary search if the bucket holds many knots).
  Eigen::Index find_span(Scalar u) const {
    const Scalar* k = knots_.data();
    const Eigen::Index n = control_.cols();
    if (!(u > k[degree_])) {
      return degree_;
    }
    if (u >= k[n]) {
      return n - 1;
    }
    const auto buckets = static_cast<Eigen::Index>(span_table_.size()) - 1;
    // Clamp in floating point before the cast (a degenerate domain may give an infinite scale).
    const Scalar x = (u - k[degree_]) * bucket_scale_;
    const Eigen::Index b =
        x < Scalar(buckets - 1) ? (x > Scalar(0) ? static_cast<Eigen::Index>(x) : 0) : buckets - 1;
    Eigen::Index s = span_table_[static_cast<std::size_t>(b)];
    const Eigen::Index hi = span_table_[static_cast<std::size_t>(b) + 1];
    while (s > degree_ && k[s] > u) {  // the bucket edge rounded above u
      --s;
    }
    if (hi - s > 8) {  // many knots in this bucket: binary search between its ends
      const Scalar* it = std::upper_bound(k + s, k + std::min(hi + 1, n), u);
      s = std::max<Eigen::Index>(s, static_cast<Eigen::Index>(it - k) - 1);
    }
    while (s + 1 < n && k[s + 1] <= u) {  // a short forward scan (also absorbs edge rounding)
      ++s;
    }
    return s;
  }

  /// The span of u for a clamped knot array of n control points (see find_span()).
  static Eigen::Index span_of(const Scalar* k, Eigen::Index n, int degree, Scalar u) {
    if (u >= k[n]) {
      return n - 1;  // knots[n-1] < knots[n] is guaranteed by the clamped ends.
    }
    if (u <= k[degree]) {
      return degree;  // clamped start: knots[k] < knots[k+1] is the first non-empty span.
    }
    // upper_bound over [k, n): the first knot > u, minus one.
    const Scalar* it = std::upper_bound(k + degree, k + n, u);
    return static_cast<Eigen::Index>(it - k) - 1;
  }

  /// The span index, searching from `hint` first (amortized O(1) for monotone queries).
  Eigen::Index find_span(Scalar u, Eigen::Index hint) const {
    const Scalar* k = knots_.data();
    const Eigen::Index n = control_.cols();
    if (hint >= degree_ && hint < n && k[hint] <= u && u < k[hint + 1]) {
      return hint;
    }
    if (hint + 1 >= degree_ && hint + 1 < n && k[hint + 1] <= u && u < k[hint + 2]) {
      return hint + 1;
    }
    return find_span(u);
  }

  /// Maps u into the domain: values within round-off (64 ulp of the domain) outside are clamped.
  /// @throws scrubplan::Error for a non-finite u or one clearly outside [u_min, u_max].
  Scalar clamp(Scalar u) const {
    const Scalar lo = u_min();
    const Scalar hi = u_max();
    if (!(u >= lo - slack_ && u <= hi + slack_)) {
      detail::fail("BSpline: parameter u=", u, " outside the domain [", lo, ", ", hi, "]");
    }
    return std::clamp(u, lo, hi);
  }

  /// p(u) by de Boor's algorithm (eq. 1–3). Does not allocate.
  /// @throws scrubplan::Error for u outside the domain (see clamp()).
  Point evaluate(Scalar u) const {
    u = clamp(u);
    return dispatch([&](auto fixed) { return de_boor<decltype(fixed)::value>(u, find_span(u)); });
  }
  Point operator()(Scalar u) const { return evaluate(u); }

  /// p(u) with a span hint (for sweeps); returns the span used through `span`.
  Point evaluate(Scalar u, Eigen::Index& span) const {
    u = clamp(u);
    span = find_span(u, span);
    const Eigen::Index s = span;
    return dispatch([&](auto fixed) { return de_boor<decltype(fixed)::value>(u, s); });
  }

  /// The derivatives p, p′, …, p^(MaxOrder) at u (eq. 4; orders above the degree are zero).
  /// Does not allocate.
  template <int MaxOrder>
  std::array<Point, MaxOrder + 1> derivatives(Scalar u) const {
    static_assert(MaxOrder >= 0, "MaxOrder must be >= 0");
    std::array<Point, MaxOrder + 1> out;
    derivatives_into(u, MaxOrder, out.data());
    return out;
  }

  /// Writes p^(0..max_order)(u) into out[0..max_order]. Does not allocate.
  /// @throws scrubplan::Error for a negative max_order or u outside the domain.
  void derivatives_into(Scalar u, int max_order, Point* out) const {
    detail::require(max_order >= 0, "BSpline::derivatives: max_order must be >= 0, got ",
                    max_order);
    u = clamp(u);
    const Eigen::Index span = find_span(u);
    dispatch([&](auto fixed) {
      derivs<decltype(fixed)::value>(u, span, max_order, out);
      return 0;
    });
  }

  /// p^(0..max_order)(u) as the columns of a Dim × (max_order + 1) matrix. Allocates.
  ControlPoints derivatives(Scalar u, int max_order) const {
    detail::require(max_order >= 0, "BSpline::derivatives: max_order must be >= 0, got ",
                    max_order);
    std::vector<Point> tmp(static_cast<std::size_t>(max_order) + 1);
    derivatives_into(u, max_order, tmp.data());
    ControlPoints out(Dim, max_order + 1);
    for (int i = 0; i <= max_order; ++i) {
      out.col(i) = tmp[static_cast<std::size_t>(i)];
    }
    return out;
  }

  /// The single derivative p^(order)(u). Does not allocate for order ≤ kMaxDegree.
  Point derivative(Scalar u, int order) const {
    detail::require(order >= 0, "BSpline::derivative: order must be >= 0, got ", order);
    if (order > degree_) {
      return Point::Zero();
    }
    std::array<Point, kMaxDegree + 1> tmp;
    derivatives_into(u, order, tmp.data());
    return tmp[static_cast<std::size_t>(order)];
  }

  /// The non-zero basis functions N_{s−k..s, k}(u) on span s (Cox–de Boor, eq. 3), written to
  /// out[0..k]. Does not allocate.
  void basis_functions(Eigen::Index span, Scalar u, Scalar* out) const {
    basis(knots_.data(), degree_, span, u, out);
  }

  /// The basis functions and their first `order` derivatives on span s:
  /// ders[r*(k+1) + j] = d^r/du^r N_{s−k+j,k}(u), r = 0..order (Piegl & Tiller A2.3).
  void basis_derivatives(Eigen::Index span, Scalar u, int order, Scalar* ders) const {
    basis_derivatives(knots_.data(), degree_, span, u, order, ders);
  }

  /// basis_derivatives() for an arbitrary knot array (used by the interpolation).
  static void basis_derivatives(const Scalar* knots, int degree, Eigen::Index span, Scalar u,
                                int order, Scalar* ders) {
    dispatch(degree, [&](auto fixed) {
      basis_ders<decltype(fixed)::value>(knots, degree, span, u, order, ders);
      return 0;
    });
  }

  /// The derivative curve p′(u) as a B-spline of degree k − 1 on the inner knots (eq. 4).
  /// @throws scrubplan::Error for a degree-1 spline (its derivative is piecewise constant and
  ///         is not representable with degree ≥ 1), or an interior knot of multiplicity equal
  ///         to the degree (the derivative jumps there).
  BSpline derivative_curve() const {
    detail::require(degree_ >= 2, "BSpline::derivative_curve needs degree >= 2, got ", degree_);
    for (std::size_t i = static_cast<std::size_t>(degree_) + 1, run = 1;
         i < static_cast<std::size_t>(control_.cols()); ++i) {
      run = knots_[i] == knots_[i - 1] ? run + 1 : 1;
      detail::require(static_cast<int>(run) < degree_, "BSpline::derivative_curve: interior knot ",
                      knots_[i], " has multiplicity ", run,
                      " = degree, so the derivative is discontinuous there and is not a "
                      "clamped spline of degree ",
                      degree_ - 1);
    }
    const Eigen::Index n = control_.cols();
    ControlPoints q(Dim, n - 1);
    for (Eigen::Index j = 0; j + 1 < n; ++j) {
      const Scalar du = knots_[static_cast<std::size_t>(j + degree_ + 1)] -
                        knots_[static_cast<std::size_t>(j + 1)];
      q.col(j) = du > Scalar(0)
                     ? Point((control_.col(j + 1) - control_.col(j)) * (Scalar(degree_) / du))
                     : Point::Zero();
    }
    Knots k(knots_.begin() + 1, knots_.end() - 1);
    return BSpline(degree_ - 1, std::move(k), std::move(q));
  }

  /// Inserts knot u `times` times (Boehm's algorithm, Piegl & Tiller A5.1). The curve is
  /// unchanged; the result has `times` more control points. Allocates.
  /// @throws scrubplan::Error if u is outside the open domain (u_min, u_max) or the resulting
  ///         multiplicity would exceed the degree.
  BSpline insert_knot(Scalar u, int times = 1) const {
    detail::require(times >= 1, "BSpline::insert_knot: times must be >= 1, got ", times);
    detail::require(std::isfinite(u) && u > u_min() && u < u_max(), "BSpline::insert_knot: u=", u,
                    " must lie strictly inside (", u_min(), ", ", u_max(), ")");
    const int p = degree_;
    const Eigen::Index n = control_.cols();
    const Eigen::Index k = find_span(u);
    int s = 0;  // current multiplicity of u
    for (const Scalar v : knots_) {
      s += (v == u) ? 1 : 0;
    }
    detail::require(s + times <= p, "BSpline::insert_knot: multiplicity of u=", u, " would be ",
                    s + times, " > degree ", p);
    const auto r = static_cast<Eigen::Index>(times);
    Knots uq(knots_.size() + static_cast<std::size_t>(times));
    for (Eigen::Index i = 0; i <= k; ++i) {
      uq[static_cast<std::size_t>(i)] = knots_[static_cast<std::size_t>(i)];
    }
    for (Eigen::Index i = 1; i <= r; ++i) {
      uq[static_cast<std::size_t>(k + i)] = u;
    }
    for (Eigen::Index i = k + 1; i < static_cast<Eigen::Index>(knots_.size()); ++i) {
      uq[static_cast<std::size_t>(i + r)] = knots_[static_cast<std::size_t>(i)];
    }
    ControlPoints q(Dim, n + r);
    for (Eigen::Index i = 0; i <= k - p; ++i) {
      q.col(i) = control_.col(i);
    }
    for (Eigen::Index i = k - s; i < n; ++i) {
      q.col(i + r) = control_.col(i);
    }
    std::array<Point, kMaxDegree + 1> rw;
    for (Eigen::Index i = 0; i <= p - s; ++i) {
      rw[static_cast<std::size_t>(i)] = control_.col(k - p + i);
    }
    Eigen::Index left = 0;
    for (Eigen::Index j = 1; j <= r; ++j) {
      left = k - p + j;
      for (Eigen::Index i = 0; i <= p - j - s; ++i) {
        const Scalar a = (u - knots_[static_cast<std::size_t>(left + i)]) /
                         (knots_[static_cast<std::size_t>(i + k + 1)] -
                          knots_[static_cast<std::size_t>(left + i)]);
        rw[static_cast<std::size_t>(i)] = a * rw[static_cast<std::size_t>(i + 1)] +
                                          (Scalar(1) - a) * rw[static_cast<std::size_t>(i)];
      }
      q.col(left) = rw[0];
      q.col(k + r - j - s) = rw[static_cast<std::size_t>(p - j - s)];
    }
    for (Eigen::Index i = left + 1; i < k - s; ++i) {
      q.col(i) = rw[static_cast<std::size_t>(i - left)];
    }
    return BSpline(p, std::move(uq), std::move(q));
  }

  /// Cox–de Boor basis on span s for an arbitrary knot array (used by the interpolation).
  static void basis(const Scalar* knots, int degree, Eigen::Index span, Scalar u, Scalar* out) {
    dispatch(degree, [&](auto fixed) {
      basis_fixed<decltype(fixed)::value>(knots, degree, span, u, out);
      return 0;
    });
  }

 private:
  template <int P>
  struct Fixed {
    static constexpr int value = P;
  };

  // Calls f(Fixed<P>) with the degree as a compile-time constant for common degrees (so the
  // inner loops unroll) and Fixed<0> (runtime degree) otherwise.
  template <typename F>
  decltype(auto) dispatch(F&& f) const {
    return dispatch(degree_, std::forward<F>(f));
  }
  template <typename F>
  static decltype(auto) dispatch(int degree, F&& f) {
    switch (degree) {
      case 1:
        return f(Fixed<1>{});
      case 2:
        return f(Fixed<2>{});
      case 3:
        return f(Fixed<3>{});
      case 5:
        return f(Fixed<5>{});
      default:
        return f(Fixed<0>{});
    }
  }

  // Piegl & Tiller A2.2 (P = 0: runtime degree).
  template <int P>
  static void basis_fixed(const Scalar* knots, int degree, Eigen::Index span, Scalar u,
                          Scalar* out) {
    constexpr int M = (P > 0 ? P : kMaxDegree) + 1;
    const int p = P > 0 ? P : degree;
    std::array<Scalar, M> left{};
    std::array<Scalar, M> right{};
    out[0] = Scalar(1);
    for (int j = 1; j <= p; ++j) {
      left[static_cast<std::size_t>(j)] = u - knots[span + 1 - j];
      right[static_cast<std::size_t>(j)] = knots[span + j] - u;
      Scalar saved = Scalar(0);
      for (int r = 0; r < j; ++r) {
        const Scalar den =
            right[static_cast<std::size_t>(r + 1)] + left[static_cast<std::size_t>(j - r)];
        const Scalar tmp = out[r] / den;
        out[r] = saved + right[static_cast<std::size_t>(r + 1)] * tmp;
        saved = left[static_cast<std::size_t>(j - r)] * tmp;
      }
      out[j] = saved;
    }
  }

  // de Boor's triangular scheme on span s (P = 0: runtime degree).
  template <int P>
  Point de_boor(Scalar u, Eigen::Index s) const {
    const int p = P > 0 ? P : degree_;
    std::array<Point, (P > 0 ? P : kMaxDegree) + 1> d;
    for (int j = 0; j <= p; ++j) {
      d[static_cast<std::size_t>(j)] = control_.col(s - p + j);
    }
    de_boor_levels(knots_.data(), s, p, p, u, d.data());
    return d[static_cast<std::size_t>(p)];
  }

  // Levels 1..levels of de Boor's triangle in place on d[0..p] = c_{s−p..s} (degree p, span s):
  // afterwards d[j] for j ≥ levels holds the level-`levels` points.
  static void de_boor_levels(const Scalar* k, Eigen::Index s, int p, int levels, Scalar u,
                             Point* d) {
    for (int r = 1; r <= levels; ++r) {
      for (int j = p; j >= r; --j) {
        const Scalar lo = k[s - p + j];
        const Scalar alpha = (u - lo) / (k[s + 1 + j - r] - lo);
        d[j] = d[j - 1] + alpha * (d[j] - d[j - 1]);
      }
    }
  }

  // Basis functions and derivatives (Piegl & Tiller A2.3), ders laid out [order+1][p+1].
  template <int P>
  static void basis_ders(const Scalar* k, int degree, Eigen::Index span, Scalar u, int order,
                         Scalar* ders) {
    constexpr int M = (P > 0 ? P : kMaxDegree) + 1;
    const int p = P > 0 ? P : degree;
    std::array<std::array<Scalar, M>, M> ndu{};
    std::array<Scalar, M> left{};
    std::array<Scalar, M> right{};
    ndu[0][0] = Scalar(1);
    for (int j = 1; j <= p; ++j) {
      left[static_cast<std::size_t>(j)] = u - k[span + 1 - j];
      right[static_cast<std::size_t>(j)] = k[span + j] - u;
      Scalar saved = Scalar(0);
      for (int r = 0; r < j; ++r) {
        // lower triangle: knot differences; upper: basis values
        ndu[static_cast<std::size_t>(j)][static_cast<std::size_t>(r)] =
            right[static_cast<std::size_t>(r + 1)] + left[static_cast<std::size_t>(j - r)];
        const Scalar tmp = ndu[static_cast<std::size_t>(r)][static_cast<std::size_t>(j - 1)] /
                           ndu[static_cast<std::size_t>(j)][static_cast<std::size_t>(r)];
        ndu[static_cast<std::size_t>(r)][static_cast<std::size_t>(j)] =
            saved + right[static_cast<std::size_t>(r + 1)] * tmp;
        saved = left[static_cast<std::size_t>(j - r)] * tmp;
      }
      ndu[static_cast<std::size_t>(j)][static_cast<std::size_t>(j)] = saved;
    }
    const int nd = std::min(order, p);
    for (int j = 0; j <= p; ++j) {
      ders[j] = ndu[static_cast<std::size_t>(j)][static_cast<std::size_t>(p)];
    }
    std::array<std::array<Scalar, M>, 2> a{};
    for (int r = 0; r <= p; ++r) {
      int s1 = 0;
      int s2 = 1;
      a[0][0] = Scalar(1);
      for (int kk = 1; kk <= nd; ++kk) {
        Scalar d = Scalar(0);
        const int rk = r - kk;
        const int pk = p - kk;
        auto& as1 = a[static_cast<std::size_t>(s1)];
        auto& as2 = a[static_cast<std::size_t>(s2)];
        if (r >= kk) {
          as2[0] = as1[0] / ndu[static_cast<std::size_t>(pk + 1)][static_cast<std::size_t>(rk)];
          d = as2[0] * ndu[static_cast<std::size_t>(rk)][static_cast<std::size_t>(pk)];
        }
        const int j1 = rk >= -1 ? 1 : -rk;
        const int j2 = (r - 1 <= pk) ? kk - 1 : p - r;
        for (int j = j1; j <= j2; ++j) {
          as2[static_cast<std::size_t>(j)] =
              (as1[static_cast<std::size_t>(j)] - as1[static_cast<std::size_t>(j - 1)]) /
              ndu[static_cast<std::size_t>(pk + 1)][static_cast<std::size_t>(rk + j)];
          d += as2[static_cast<std::size_t>(j)] *
               ndu[static_cast<std::size_t>(rk + j)][static_cast<std::size_t>(pk)];
        }
        if (r <= pk) {
          as2[static_cast<std::size_t>(kk)] =
              -as1[static_cast<std::size_t>(kk - 1)] /
              ndu[static_cast<std::size_t>(pk + 1)][static_cast<std::size_t>(r)];
          d += as2[static_cast<std::size_t>(kk)] *
               ndu[static_cast<std::size_t>(r)][static_cast<std::size_t>(pk)];
        }
        ders[kk * (p + 1) + r] = d;
        std::swap(s1, s2);
      }
    }
    Scalar fac = Scalar(p);
    for (int kk = 1; kk <= nd; ++kk) {
      for (int j = 0; j <= p; ++j) {
        ders[kk * (p + 1) + j] *= fac;
      }
      fac *= Scalar(p - kk);
    }
    for (int kk = nd + 1; kk <= order; ++kk) {
      for (int j = 0; j <= p; ++j) {
        ders[kk * (p + 1) + j] = Scalar(0);
      }
    }
  }

  // p^(0..max_order)(u) on span s from the derivative control points of the span window
  // (Piegl & Tiller eq. 3.8: P^(k)_i = (p−k+1)(P^(k−1)_{i+1} − P^(k−1)_i) / (u_{i+p+1} − u_{i+k}),
  // the discrete form of eq. 4), each evaluated by de Boor at degree p − k on the knots shifted
  // by k. O(p²) per order, no tables.
  template <int P>
  void derivs(Scalar u, Eigen::Index span, int max_order, Point* out) const {
    constexpr int M = (P > 0 ? P : kMaxDegree) + 1;
    const int p = P > 0 ? P : degree_;
    const Scalar* k = knots_.data();
    std::array<Point, M> q;  // the level-r window Q^(r)_{s−p .. s−r}
    for (int j = 0; j <= p; ++j) {
      q[static_cast<std::size_t>(j)] = control_.col(span - p + j);
    }
    const int nd = std::min(max_order, p);
    if (nd == 1) {
      // Position and tangent at once: de Boor to level p − 1, then the last level's two points
      // give p(u) (their blend) and p′(u) = p·(d_p − d_{p−1}) / (u_{s+1} − u_s).
      de_boor_levels(k, span, p, p - 1, u, q.data());
      const Scalar h = k[span + 1] - k[span];
      const Point diff = q[static_cast<std::size_t>(p)] - q[static_cast<std::size_t>(p - 1)];
      out[0] = q[static_cast<std::size_t>(p - 1)] + ((u - k[span]) / h) * diff;
      out[1] = diff * (Scalar(p) / h);
      for (int kk = 2; kk <= max_order; ++kk) {
        out[kk] = Point::Zero();
      }
      return;
    }
    for (int r = 0; r <= nd; ++r) {
      if (r > 0) {
        for (int j = 0; j <= p - r; ++j) {
          const Eigen::Index i = span - p + j;
          q[static_cast<std::size_t>(j)] =
              (q[static_cast<std::size_t>(j + 1)] - q[static_cast<std::size_t>(j)]) *
              (Scalar(p - r + 1) / (k[i + p + 1] - k[i + r]));
        }
      }
      std::array<Point, M> d;
      for (int j = 0; j <= p - r; ++j) {
        d[static_cast<std::size_t>(j)] = q[static_cast<std::size_t>(j)];
      }
      out[r] = de_boor_window(k + r, span - r, p - r, u, d.data());
    }
    for (int kk = nd + 1; kk <= max_order; ++kk) {
      out[kk] = Point::Zero();
    }
  }

  // de Boor's scheme on a local window d[0..q] = c_{s−q..s} with knots t (degree q, span s).
  static Point de_boor_window(const Scalar* t, Eigen::Index s, int q, Scalar u, Point* d) {
    de_boor_levels(t, s, q, q, u, d);
    return d[q];
  }

  // The bucket table of find_span(): span_table_[b] is the span holding the start of bucket b;
  // one bucket per span on average.
  void build_span_table() {
    const Eigen::Index n = control_.cols();
    const Scalar lo = u_min();
    const Scalar hi = u_max();
    slack_ = Scalar(64) * std::numeric_limits<Scalar>::epsilon() *
             std::max({std::abs(lo), std::abs(hi), hi - lo});
    const Eigen::Index buckets = std::max<Eigen::Index>(4, n - degree_);
    span_table_.resize(static_cast<std::size_t>(buckets) + 1);
    bucket_scale_ = Scalar(buckets) / (hi - lo);
    if (!std::isfinite(bucket_scale_)) {
      bucket_scale_ = Scalar(0);  // every query starts at bucket 0 and scans: slow, correct
    }
    Eigen::Index s = degree_;
    // The table is only a first guess (find_span() corrects it both ways), so the bucket edges
    // need not be rounded in any particular way: no division per bucket.
    const Scalar width = (hi - lo) / Scalar(buckets);
    for (Eigen::Index b = 0; b <= buckets; ++b) {
      const Scalar ub = lo + width * Scalar(b);
      while (s + 1 < n && knots_[static_cast<std::size_t>(s + 1)] <= ub) {
        ++s;
      }
      span_table_[static_cast<std::size_t>(b)] = s;
    }
  }

  void validate() const {
    using detail::require;
    require(degree_ >= 1 && degree_ <= kMaxDegree, "BSpline: degree must be in [1, ", kMaxDegree,
            "], got ", degree_);
    const auto n = control_.cols();
    const auto m1 = static_cast<Eigen::Index>(knots_.size());
    require(n >= degree_ + 1, "BSpline: need at least degree+1 = ", degree_ + 1,
            " control points, got ", n);
    require(m1 == n + degree_ + 1, "BSpline: knot count must be n + degree + 1 = ", n + degree_ + 1,
            ", got ", m1);
    // One branch-free pass (finite and sorted); the detailed pass below only names the
    // offending knot when it fails.
    bool knots_ok = std::isfinite(knots_[0]);
    for (Eigen::Index i = 1; i < m1; ++i) {
      const Scalar v = knots_[static_cast<std::size_t>(i)];
      knots_ok &= (knots_[static_cast<std::size_t>(i - 1)] <= v) &&
                  (v <= std::numeric_limits<Scalar>::max());
    }
    for (Eigen::Index i = 0; i < m1 && !knots_ok; ++i) {
      const Scalar v = knots_[static_cast<std::size_t>(i)];
      require(std::isfinite(v), "BSpline: knot ", i, " is not finite");
      if (i > 0) {
        require(knots_[static_cast<std::size_t>(i - 1)] <= v,
                "BSpline: knots must be "
                "non-decreasing, knot ",
                i - 1, " = ", knots_[static_cast<std::size_t>(i - 1)], " > knot ", i, " = ", v);
      }
    }
    for (int i = 1; i <= degree_; ++i) {
      require(knots_[static_cast<std::size_t>(i)] == knots_[0],
              "BSpline: knot vector is not clamped at the start (first degree+1 knots differ)");
      require(knots_[static_cast<std::size_t>(m1 - 1 - i)] == knots_.back(),
              "BSpline: knot vector is not clamped at the end (last degree+1 knots differ)");
    }
    require(u_min() < u_max(), "BSpline: empty domain [", u_min(), ", ", u_max(), "]");
    require(knots_[static_cast<std::size_t>(degree_ + 1)] > u_min() &&
                knots_[static_cast<std::size_t>(n - 1)] < u_max(),
            "BSpline: end knots must have multiplicity exactly degree+1 = ", degree_ + 1);
    // Interior multiplicity ≤ degree (a knot of multiplicity degree+1 would split the curve).
    Eigen::Index run = 1;
    for (Eigen::Index i = degree_ + 2; i < n; ++i) {
      run = (knots_[static_cast<std::size_t>(i)] == knots_[static_cast<std::size_t>(i - 1)])
                ? run + 1
                : 1;
      require(run <= degree_, "BSpline: interior knot ", knots_[static_cast<std::size_t>(i)],
              " has multiplicity > degree ", degree_);
    }
    require(control_.allFinite(), "BSpline: control points must be finite");
  }

  int degree_;
  Knots knots_;
  ControlPoints control_;
  std::vector<Eigen::Index> span_table_;
  Scalar bucket_scale_ = Scalar(0);
  Scalar slack_ = Scalar(0);
};

/// A BSpline converted once to one polynomial per non-empty knot span (power basis in the local
/// parameter t = (u − u_s)/(u_{s+1} − u_s) ∈ [0, 1]), for fast repeated evaluation:
///
///   p(u) = Σ_{j=0..k} c_{s,j} t^j,  c_{s,j} = C(k, j) Δ^j b_{s,0},
///
/// with b_{s,0..k} the Bézier points of span s (Boehm knot insertion, Piegl & Tiller A5.6) and
/// Δ^j their forward differences (taken as differences of nearby points, so that the
/// coefficients carry no cancellation error on smooth curves). Evaluation is Horner's scheme on
/// the span found from a bucket table: no division, no de Boor triangle. p(u) agrees with
/// BSpline::evaluate() to a few ulp of the coordinates on smooth curves (tested: ≤ 4ε·|p|∞ on
/// fitted scan lines). The power basis is conditioned like 3^k: on random control polygons the
/// bound is 4·3^k·ε·max|d_j| (k = degree; 108ε for cubics); derivatives likewise relative to
/// their size.
///
/// Same domain rule as BSpline (u within 64 ulp outside the domain is clamped, beyond that or
/// NaN throws). Built in O(n·k²); assign() rebuilds in place, reusing the buffers. Evaluation
/// does not allocate and is safe from several threads at once.
template <typename Scalar_, int Dim_ = 3>
class BSplineEvaluator {
 public:
  using Scalar = Scalar_;
  static constexpr int Dim = Dim_;
  using Spline = BSpline<Scalar, Dim>;
  using Point = Eigen::Matrix<Scalar, Dim, 1>;

  /// An empty evaluator: every evaluation throws until assign() is called.
  BSplineEvaluator() = default;
  explicit BSplineEvaluator(const Spline& spline) { assign(spline); }

  /// Rebuilds from `spline`, reusing this evaluator's buffers (no allocation when the new
  /// spline has no more spans than any spline assigned before).
  void assign(const Spline& spline) {
    const int p = spline.degree();
    const auto& U = spline.knots();
    const auto& P = spline.control_points();
    degree_ = p;
    stride_ = 2 + (p + 1) * Dim;
    lo_ = spline.u_min();
    hi_ = spline.u_max();
    slack_ = Scalar(64) * std::numeric_limits<Scalar>::epsilon() *
             std::max({std::abs(lo_), std::abs(hi_), hi_ - lo_});
    // Pieces = distinct knot values inside the domain, minus one.
    Eigen::Index pieces = 0;
    for (std::size_t i = static_cast<std::size_t>(p); i < static_cast<std::size_t>(P.cols()); ++i) {
      pieces += U[i + 1] > U[i] ? 1 : 0;
    }
    detail::require(pieces < (Eigen::Index{1} << 31), "BSplineEvaluator: too many spans");
    pieces_ = pieces;
    brk_.resize(static_cast<std::size_t>(pieces) + 1);
    coef_.resize(static_cast<std::size_t>(pieces) * static_cast<std::size_t>(stride_));
    speed_.resize(static_cast<std::size_t>(pieces) * static_cast<std::size_t>(2 * p - 1));
    // Piegl & Tiller A5.6 (DecomposeCurve): Bézier points of each non-empty span in turn.
    std::array<Point, Spline::kMaxDegree + 1> cur;
    std::array<Point, Spline::kMaxDegree + 1> next;
    std::array<Scalar, Spline::kMaxDegree + 1> alphas{};
    const Eigen::Index m = static_cast<Eigen::Index>(U.size()) - 1;
    Eigen::Index a = p;
    Eigen::Index b = p + 1;
    Eigen::Index nb = 0;
    for (int i = 0; i <= p; ++i) {
      cur[static_cast<std::size_t>(i)] = P.col(i);
    }
    const auto knot = [&U](Eigen::Index i) { return U[static_cast<std::size_t>(i)]; };
    while (b < m) {
      const Eigen::Index i0 = b;
      while (b < m && knot(b + 1) == knot(b)) {
        ++b;
      }
      const int mult = static_cast<int>(b - i0 + 1);
      if (mult < p) {
        const Scalar numer = knot(b) - knot(a);
        for (int j = p; j > mult; --j) {
          alphas[static_cast<std::size_t>(j - mult - 1)] = numer / (knot(a + j) - knot(a));
        }
        const int r = p - mult;
        for (int j = 1; j <= r; ++j) {
          const int save = r - j;
          const int s = mult + j;
          for (int k = p; k >= s; --k) {
            const Scalar alpha = alphas[static_cast<std::size_t>(k - s)];
            cur[static_cast<std::size_t>(k)] =
                alpha * cur[static_cast<std::size_t>(k)] +
                (Scalar(1) - alpha) * cur[static_cast<std::size_t>(k - 1)];
          }
          if (b < m) {
            next[static_cast<std::size_t>(save)] = cur[static_cast<std::size_t>(p)];
          }
        }
      }
      store_piece(nb, knot(a), knot(b), cur.data());
      ++nb;
      if (b < m) {
        for (int i = std::max(0, p - mult); i <= p; ++i) {
          next[static_cast<std::size_t>(i)] = P.col(b - p + i);
        }
        std::swap(cur, next);
        a = b;
        ++b;
      }
    }
    brk_[static_cast<std::size_t>(pieces)] = std::numeric_limits<Scalar>::infinity();
    // Bucket table: table_[b] = the piece holding the start of bucket b (a first guess).
    const Eigen::Index buckets = std::max<Eigen::Index>(4, pieces);
    table_.resize(static_cast<std::size_t>(buckets));
    scale_ = Scalar(buckets) / (hi_ - lo_);
    if (!std::isfinite(scale_)) {
      scale_ = Scalar(0);
    }
    const Scalar width = (hi_ - lo_) / Scalar(buckets);
    Eigen::Index s = 0;
    for (Eigen::Index bk = 0; bk < buckets; ++bk) {
      const Scalar ub = lo_ + width * Scalar(bk);
      while (s + 1 < pieces && brk_[static_cast<std::size_t>(s + 1)] <= ub) {
        ++s;
      }
      table_[static_cast<std::size_t>(bk)] = static_cast<std::uint32_t>(s);
    }
    buckets_ = buckets;
  }

  bool empty() const { return pieces_ == 0; }
  int degree() const { return degree_; }
  /// The number of polynomial pieces (non-empty knot spans).
  Eigen::Index num_pieces() const { return pieces_; }
  Scalar u_min() const { return lo_; }
  Scalar u_max() const { return hi_; }
  /// The parameter range [piece_start(i), piece_end(i)] of piece i.
  Scalar piece_start(Eigen::Index i) const { return brk_[static_cast<std::size_t>(i)]; }
  Scalar piece_end(Eigen::Index i) const {
    return i + 1 < pieces_ ? brk_[static_cast<std::size_t>(i) + 1] : hi_;
  }

  /// BSpline::clamp(): round-off excursions clamped, anything else throws.
  Scalar clamp(Scalar u) const {
    if (!(u >= lo_ - slack_ && u <= hi_ + slack_)) {
      detail::require(!empty(), "BSplineEvaluator: evaluated before assign()");
      detail::fail("BSplineEvaluator: parameter u=", u, " outside the domain [", lo_, ", ", hi_,
                   "]");
    }
    return std::clamp(u, lo_, hi_);
  }

  /// The piece i with piece_start(i) ≤ u < piece_end(i) (the last piece for u = u_max).
  /// @pre u inside [u_min, u_max] (see clamp()). O(1) on average.
  Eigen::Index find_piece(Scalar u) const {
    const Scalar x = (u - lo_) * scale_;
    const Eigen::Index bk = x < Scalar(buckets_ - 1)
                                ? (x > Scalar(0) ? static_cast<Eigen::Index>(x) : 0)
                                : buckets_ - 1;
    Eigen::Index i = table_[static_cast<std::size_t>(bk)];
    const Scalar* brk = brk_.data();
    while (brk[i + 1] <= u) {  // brk[pieces] = +inf stops it
      ++i;
    }
    while (i > 0 && brk[i] > u) {
      --i;
    }
    return i;
  }
  /// find_piece() trying `hint` and its successor first (sweeps).
  Eigen::Index find_piece(Scalar u, Eigen::Index hint) const {
    const Scalar* brk = brk_.data();
    if (hint >= 0 && hint < pieces_ && brk[hint] <= u) {
      if (u < brk[hint + 1]) {
        return hint;
      }
      if (hint + 1 < pieces_ && u < brk[hint + 2]) {
        return hint + 1;
      }
    }
    return find_piece(u);
  }

  /// p(u). Does not allocate. @throws scrubplan::Error for u outside the domain.
  Point evaluate(Scalar u) const {
    u = clamp(u);
    return evaluate_on(find_piece(u), u);
  }
  Point operator()(Scalar u) const { return evaluate(u); }
  /// p(u) with a piece hint carried along a sweep (updated to the piece used).
  Point evaluate(Scalar u, Eigen::Index& piece) const {
    u = clamp(u);
    piece = find_piece(u, piece);
    return evaluate_on(piece, u);
  }

  /// p, p′, …, p^(MaxOrder) at u (orders above the degree are zero). Does not allocate.
  template <int MaxOrder>
  std::array<Point, MaxOrder + 1> derivatives(Scalar u) const {
    u = clamp(u);
    return derivatives_on<MaxOrder>(find_piece(u), u);
  }
  template <int MaxOrder>
  std::array<Point, MaxOrder + 1> derivatives(Scalar u, Eigen::Index& piece) const {
    u = clamp(u);
    piece = find_piece(u, piece);
    return derivatives_on<MaxOrder>(piece, u);
  }

  /// p(u) on a known piece, unchecked (u is not clamped; outside the piece the polynomial is
  /// extrapolated). @pre 0 ≤ piece < num_pieces().
  Point evaluate_on(Eigen::Index piece, Scalar u) const {
    return dispatch([&](auto fixed) { return horner<decltype(fixed)::value>(piece, u); });
  }
  /// p′(u) alone on a known piece, unchecked. @pre 0 ≤ piece < num_pieces().
  Point first_derivative_on(Eigen::Index piece, Scalar u) const {
    return dispatch([&](auto fixed) {
      constexpr int P = decltype(fixed)::value;
      const int p = P > 0 ? P : degree_;
      const Scalar* rec =
          coef_.data() + static_cast<std::size_t>(piece) * static_cast<std::size_t>(stride_);
      const Scalar t = (u - rec[0]) * rec[1];
      const Scalar* c = rec + 2;
      Point r = Eigen::Map<const Point>(c + p * Dim) * Scalar(p);
      for (int j = p - 1; j >= 1; --j) {
        r = r * t + Eigen::Map<const Point>(c + j * Dim) * Scalar(j);
      }
      return Point(r * rec[1]);
    });
  }
  /// The speed |p′(u)| on a known piece, unchecked, from the piece's polynomial
  /// |p′|²·h² = Σ q_m t^m (degree 2k − 2, built once): one scalar Horner and a square root
  /// (degrees ≤ 3; above, |first_derivative_on()|).
  /// Its absolute error is a few ulp of the hodograph's coefficients (so its relative error
  /// grows where |p′| → 0). @pre 0 ≤ piece < num_pieces().
  Scalar speed_on(Eigen::Index piece, Scalar u) const {
    if (degree_ > 3) {  // |p′|² in powers of t is too ill-conditioned above cubics
      return first_derivative_on(piece, u).norm();
    }
    const Scalar* rec =
        coef_.data() + static_cast<std::size_t>(piece) * static_cast<std::size_t>(stride_);
    const Scalar t = (u - rec[0]) * rec[1];
    const int deg = 2 * degree_ - 2;
    const Scalar* q =
        speed_.data() + static_cast<std::size_t>(piece) * static_cast<std::size_t>(deg + 1);
    Scalar v = q[deg];
    for (int m = deg - 1; m >= 0; --m) {
      v = v * t + q[m];
    }
    return std::sqrt(std::max(v, Scalar(0))) * rec[1];
  }

  /// p, p′, …, p^(MaxOrder) on a known piece, unchecked. @pre 0 ≤ piece < num_pieces().
  template <int MaxOrder>
  std::array<Point, MaxOrder + 1> derivatives_on(Eigen::Index piece, Scalar u) const {
    static_assert(MaxOrder >= 0, "MaxOrder must be >= 0");
    return dispatch(
        [&](auto fixed) { return horner_derivs<decltype(fixed)::value, MaxOrder>(piece, u); });
  }

 private:
  template <int P>
  struct Fixed {
    static constexpr int value = P;
  };
  template <typename F>
  decltype(auto) dispatch(F&& f) const {
    switch (degree_) {
      case 1:
        return f(Fixed<1>{});
      case 2:
        return f(Fixed<2>{});
      case 3:
        return f(Fixed<3>{});
      case 5:
        return f(Fixed<5>{});
      default:
        return f(Fixed<0>{});
    }
  }

  // Record of piece i: [u_s, 1/h, c_0 (Dim), c_1 (Dim), …, c_k (Dim)].
  void store_piece(Eigen::Index i, Scalar ua, Scalar ub, Point* bez) {
    const int p = degree_;
    brk_[static_cast<std::size_t>(i)] = ua;
    Scalar* rec = coef_.data() + static_cast<std::size_t>(i) * static_cast<std::size_t>(stride_);
    rec[0] = ua;
    rec[1] = Scalar(1) / (ub - ua);
    // Forward differences in place: bez[j] = Δ^j b_0.
    for (int r = 1; r <= p; ++r) {
      for (int j = p; j >= r; --j) {
        bez[j] = bez[j] - bez[j - 1];
      }
    }
    Scalar binom = Scalar(1);  // C(p, j)
    for (int j = 0; j <= p; ++j) {
      Eigen::Map<Point>(rec + 2 + j * Dim) = bez[j] * binom;
      binom = binom * Scalar(p - j) / Scalar(j + 1);
    }
    // |p′|²·h² as a polynomial in t: e_i = (i + 1)·c_{i+1}, q_m = Σ_{i+j=m} e_i·e_j.
    const int deg = 2 * p - 2;
    Scalar* q = speed_.data() + static_cast<std::size_t>(i) * static_cast<std::size_t>(deg + 1);
    for (int m = 0; m <= deg; ++m) {
      Scalar sum = Scalar(0);
      for (int a = std::max(0, m - (p - 1)); a <= std::min(m, p - 1); ++a) {
        const Eigen::Map<const Point> ea(rec + 2 + (a + 1) * Dim);
        const Eigen::Map<const Point> eb(rec + 2 + (m - a + 1) * Dim);
        sum += Scalar((a + 1) * (m - a + 1)) * ea.dot(eb);
      }
      q[m] = sum;
    }
  }

  template <int P>
  Point horner(Eigen::Index piece, Scalar u) const {
    const int p = P > 0 ? P : degree_;
    const Scalar* rec =
        coef_.data() + static_cast<std::size_t>(piece) * static_cast<std::size_t>(stride_);
    const Scalar t = (u - rec[0]) * rec[1];
    const Scalar* c = rec + 2;
    Point r = Eigen::Map<const Point>(c + p * Dim);
    for (int j = p - 1; j >= 0; --j) {
      r = r * t + Eigen::Map<const Point>(c + j * Dim);
    }
    return r;
  }

  template <int P, int K>
  std::array<Point, K + 1> horner_derivs(Eigen::Index piece, Scalar u) const {
    const int p = P > 0 ? P : degree_;
    const Scalar* rec =
        coef_.data() + static_cast<std::size_t>(piece) * static_cast<std::size_t>(stride_);
    const Scalar t = (u - rec[0]) * rec[1];
    const Scalar* c = rec + 2;
    // Horner for a polynomial and its derivatives: d[r] accumulates p^(r)(t) / r!.
    std::array<Point, K + 1> d;
    d[0] = Eigen::Map<const Point>(c + p * Dim);
    for (int r = 1; r <= K; ++r) {
      d[static_cast<std::size_t>(r)].setZero();
    }
    for (int j = p - 1; j >= 0; --j) {
      for (int r = std::min(K, p - j); r >= 1; --r) {
        d[static_cast<std::size_t>(r)] =
            d[static_cast<std::size_t>(r)] * t + d[static_cast<std::size_t>(r - 1)];
      }
      d[0] = d[0] * t + Eigen::Map<const Point>(c + j * Dim);
    }
    Scalar f = Scalar(1);  // r! / h^r
    for (int r = 1; r <= K; ++r) {
      f *= Scalar(r) * rec[1];
      d[static_cast<std::size_t>(r)] *= f;
    }
    return d;
  }

  int degree_ = 0;
  int stride_ = 0;
  Eigen::Index pieces_ = 0;
  Eigen::Index buckets_ = 1;
  Scalar lo_ = std::numeric_limits<Scalar>::infinity();
  Scalar hi_ = -std::numeric_limits<Scalar>::infinity();
  Scalar slack_ = Scalar(0);
  Scalar scale_ = Scalar(0);
  std::vector<Scalar> brk_;    // piece starts, then +inf
  std::vector<Scalar> coef_;   // the piece records
  std::vector<Scalar> speed_;  // per piece: |p′|²·h² in powers of t
  std::vector<std::uint32_t> table_;
};

using BSpline3d = BSpline<double, 3>;
using BSpline3f = BSpline<float, 3>;
using BSpline2d = BSpline<double, 2>;

}  // namespace scrubplan
