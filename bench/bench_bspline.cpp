// bench/bench_bspline.cpp — evaluation throughput of a fitted cubic 3-D scan line:
// scrubplan::BSpline (double, float) vs Eigen::Spline<double,3> (runtime degree) and
// Eigen::Spline<double,3,3> (degree fixed at compile time), on the same knots, control points
// and parameter values.
//
// Names: BM_<what>_<order>/<impl>/<n>, with
//   what  = Eval (position) or EvalD1 (position + first derivative),
//   order = random (u uniform in [0, 1)) or sorted (the same u sorted: a sweep),
//   impl  = scrubplan, scrubplan_hint (evaluate(u, span) with the span carried along the sweep),
//           evaluator, evaluator_hint, evaluator_float (BSplineEvaluator: per-span power basis,
//           built once outside the timed loop),
//           scrubplan_float, scrubplan_float_hint, eigen_dyn (Spline<double,3>), eigen_deg3
//           (Spline<double,3,3>); the hint variants exist for sorted u only (derivatives<1> has
//           no hint overload),
//   n     = data points of the fitted line (n control points).
// Items are points evaluated (items_per_second = points/s); each result is stored into an
// output array, as a sampler would.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "eigen_splines.hpp"
#include "scan_line.hpp"
#include "scrubplan/curve/bspline.hpp"
#include "scrubplan/curve/interpolation.hpp"

namespace {

namespace sb = scrubplan_bench;
using EigenDyn = Eigen::Spline<double, 3>;
using EigenDeg3 = Eigen::Spline<double, 3, 3>;

constexpr std::size_t kQueries = std::size_t{1} << 14;

struct Setup {
  scrubplan::BSpline3d sd;
  scrubplan::BSpline3f sf;
  scrubplan::BSplineEvaluator<double, 3> ev;
  scrubplan::BSplineEvaluator<float, 3> evf;
  EigenDyn edyn;
  EigenDeg3 edeg3;
  std::vector<double> u_random, u_sorted;
  std::vector<float> uf_random, uf_sorted;
};

template <typename T>
std::vector<float> to_float(const std::vector<T>& v) {
  std::vector<float> out(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    // float(u) may round up to 1.0f: still inside the domain [0, 1].
    out[i] = static_cast<float>(v[i]);
  }
  return out;
}

const Setup& setup(Eigen::Index n) {
  static std::map<Eigen::Index, std::unique_ptr<Setup>> cache;
  auto& slot = cache[n];
  if (!slot) {
    const Eigen::Matrix3Xd& pts = sb::scan_line(n);
    auto fd = scrubplan::interpolate(pts);
    const Eigen::Matrix3Xf ptsf = pts.cast<float>();
    auto ff = scrubplan::interpolate(ptsf);
    const auto& k = fd.spline->knots();
    const EigenDyn::KnotVectorType ek =
        Eigen::Map<const EigenDyn::KnotVectorType>(k.data(), static_cast<Eigen::Index>(k.size()));
    const EigenDyn::ControlPointVectorType ec = fd.spline->control_points();
    scrubplan::BSplineEvaluator<double, 3> ev(*fd.spline);
    scrubplan::BSplineEvaluator<float, 3> evf(*ff.spline);
    slot = std::make_unique<Setup>(Setup{std::move(*fd.spline),
                                         std::move(*ff.spline),
                                         std::move(ev),
                                         std::move(evf),
                                         EigenDyn(ek, ec),
                                         EigenDeg3(ek, ec),
                                         sb::random_params(kQueries, false),
                                         sb::random_params(kQueries, true),
                                         {},
                                         {}});
    slot->uf_random = to_float(slot->u_random);
    slot->uf_sorted = to_float(slot->u_sorted);
  }
  return *slot;
}

// Largest |ours − other| over the query points (a sanity check that all evaluate one curve).
template <typename E>
double max_diff(const Setup& s, const E& e) {
  double m = 0.0;
  for (const double u : s.u_random) {
    m = std::max(m, (s.sd.evaluate(u) - e(u).matrix()).cwiseAbs().maxCoeff());
  }
  return m;
}

enum class Impl {
  scrubplan,
  scrubplan_hint,
  evaluator,
  evaluator_hint,
  evaluator_float,
  scrubplan_float,
  scrubplan_float_hint,
  eigen_dyn,
  eigen_deg3
};

template <Impl I>
void BM_Eval(benchmark::State& state, bool sorted) {
  const Setup& s = setup(state.range(0));
  const std::vector<double>& u = sorted ? s.u_sorted : s.u_random;
  const std::vector<float>& uf = sorted ? s.uf_sorted : s.uf_random;
  const auto nq = static_cast<Eigen::Index>(kQueries);
  Eigen::Matrix3Xd out(3, nq);
  Eigen::Matrix3Xf outf(3, nq);
  for (auto _ : state) {
    if constexpr (I == Impl::scrubplan) {
      for (Eigen::Index i = 0; i < nq; ++i) {
        out.col(i) = s.sd.evaluate(u[static_cast<std::size_t>(i)]);
      }
    } else if constexpr (I == Impl::scrubplan_hint) {
      Eigen::Index span = 0;
      for (Eigen::Index i = 0; i < nq; ++i) {
        out.col(i) = s.sd.evaluate(u[static_cast<std::size_t>(i)], span);
      }
    } else if constexpr (I == Impl::evaluator) {
      for (Eigen::Index i = 0; i < nq; ++i) {
        out.col(i) = s.ev.evaluate(u[static_cast<std::size_t>(i)]);
      }
    } else if constexpr (I == Impl::evaluator_hint) {
      Eigen::Index piece = 0;
      for (Eigen::Index i = 0; i < nq; ++i) {
        out.col(i) = s.ev.evaluate(u[static_cast<std::size_t>(i)], piece);
      }
    } else if constexpr (I == Impl::evaluator_float) {
      for (Eigen::Index i = 0; i < nq; ++i) {
        outf.col(i) = s.evf.evaluate(uf[static_cast<std::size_t>(i)]);
      }
    } else if constexpr (I == Impl::scrubplan_float) {
      for (Eigen::Index i = 0; i < nq; ++i) {
        outf.col(i) = s.sf.evaluate(uf[static_cast<std::size_t>(i)]);
      }
    } else if constexpr (I == Impl::scrubplan_float_hint) {
      Eigen::Index span = 0;
      for (Eigen::Index i = 0; i < nq; ++i) {
        outf.col(i) = s.sf.evaluate(uf[static_cast<std::size_t>(i)], span);
      }
    } else if constexpr (I == Impl::eigen_dyn) {
      for (Eigen::Index i = 0; i < nq; ++i) {
        out.col(i) = s.edyn(u[static_cast<std::size_t>(i)]);
      }
    } else {
      for (Eigen::Index i = 0; i < nq; ++i) {
        out.col(i) = s.edeg3(u[static_cast<std::size_t>(i)]);
      }
    }
    benchmark::DoNotOptimize(out.data());
    benchmark::DoNotOptimize(outf.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * nq);
  if constexpr (I == Impl::evaluator || I == Impl::evaluator_hint) {
    state.counters["diff_vs_ours_m"] = max_diff(s, s.ev);
  } else if constexpr (I == Impl::eigen_dyn) {
    state.counters["diff_vs_ours_m"] = max_diff(s, s.edyn);
  } else if constexpr (I == Impl::eigen_deg3) {
    state.counters["diff_vs_ours_m"] = max_diff(s, s.edeg3);
  }
}

template <Impl I>
void BM_EvalD1(benchmark::State& state, bool sorted) {
  const Setup& s = setup(state.range(0));
  const std::vector<double>& u = sorted ? s.u_sorted : s.u_random;
  const std::vector<float>& uf = sorted ? s.uf_sorted : s.uf_random;
  const auto nq = static_cast<Eigen::Index>(kQueries);
  Eigen::Matrix3Xd pos(3, nq), der(3, nq);
  Eigen::Matrix3Xf posf(3, nq), derf(3, nq);
  for (auto _ : state) {
    for (Eigen::Index i = 0; i < nq; ++i) {
      const auto q = static_cast<std::size_t>(i);
      if constexpr (I == Impl::scrubplan) {
        const auto d = s.sd.derivatives<1>(u[q]);
        pos.col(i) = d[0];
        der.col(i) = d[1];
      } else if constexpr (I == Impl::evaluator) {
        const auto d = s.ev.derivatives<1>(u[q]);
        pos.col(i) = d[0];
        der.col(i) = d[1];
      } else if constexpr (I == Impl::scrubplan_float) {
        const auto d = s.sf.derivatives<1>(uf[q]);
        posf.col(i) = d[0];
        derf.col(i) = d[1];
      } else if constexpr (I == Impl::eigen_dyn) {
        const auto d = s.edyn.derivatives<1>(u[q], 1);
        pos.col(i) = d.col(0).matrix();
        der.col(i) = d.col(1).matrix();
      } else {
        const auto d = s.edeg3.derivatives<1>(u[q], 1);
        pos.col(i) = d.col(0).matrix();
        der.col(i) = d.col(1).matrix();
      }
    }
    benchmark::DoNotOptimize(pos.data());
    benchmark::DoNotOptimize(der.data());
    benchmark::DoNotOptimize(posf.data());
    benchmark::DoNotOptimize(derf.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * nq);
}

// Profiling variants (where the time of evaluate(u) goes, random u):
//  * find_span:   the span search alone (std::upper_bound over the knots);
//  * known_span:  evaluate(u, span) with the exact span precomputed, so the hint check hits and
//                 only clamp + de Boor remain.
void BM_Profile_find_span(benchmark::State& state) {
  const Setup& s = setup(state.range(0));
  Eigen::Index sum = 0;
  for (auto _ : state) {
    for (const double u : s.u_random) {
      sum += s.sd.find_span(u);
    }
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(kQueries));
}
BENCHMARK(BM_Profile_find_span)->Name("BM_Profile_random/find_span")->Arg(1000)->Arg(100'000);

void BM_Profile_known_span(benchmark::State& state) {
  const Setup& s = setup(state.range(0));
  std::vector<Eigen::Index> spans(kQueries);
  for (std::size_t i = 0; i < kQueries; ++i) {
    spans[i] = s.sd.find_span(s.u_random[i]);
  }
  const auto nq = static_cast<Eigen::Index>(kQueries);
  Eigen::Matrix3Xd out(3, nq);
  for (auto _ : state) {
    for (Eigen::Index i = 0; i < nq; ++i) {
      Eigen::Index span = spans[static_cast<std::size_t>(i)];
      out.col(i) = s.sd.evaluate(s.u_random[static_cast<std::size_t>(i)], span);
    }
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * nq);
}
BENCHMARK(BM_Profile_known_span)
    ->Name("BM_Profile_random/eval_known_span")
    ->Arg(1000)
    ->Arg(100'000);

template <typename F>
void add(const std::string& name, F f, bool sorted) {
  benchmark::RegisterBenchmark(name.c_str(), f, sorted)->Arg(1000)->Arg(100'000);
}

[[maybe_unused]] const bool registered = [] {
  for (const bool sorted : {false, true}) {
    const std::string o = sorted ? "sorted" : "random";
    add("BM_Eval_" + o + "/scrubplan", BM_Eval<Impl::scrubplan>, sorted);
    if (sorted) {
      add("BM_Eval_" + o + "/scrubplan_hint", BM_Eval<Impl::scrubplan_hint>, sorted);
    }
    add("BM_Eval_" + o + "/evaluator", BM_Eval<Impl::evaluator>, sorted);
    if (sorted) {
      add("BM_Eval_" + o + "/evaluator_hint", BM_Eval<Impl::evaluator_hint>, sorted);
    }
    add("BM_Eval_" + o + "/evaluator_float", BM_Eval<Impl::evaluator_float>, sorted);
    add("BM_Eval_" + o + "/scrubplan_float", BM_Eval<Impl::scrubplan_float>, sorted);
    if (sorted) {
      add("BM_Eval_" + o + "/scrubplan_float_hint", BM_Eval<Impl::scrubplan_float_hint>, sorted);
    }
    add("BM_Eval_" + o + "/eigen_dyn", BM_Eval<Impl::eigen_dyn>, sorted);
    add("BM_Eval_" + o + "/eigen_deg3", BM_Eval<Impl::eigen_deg3>, sorted);
  }
  for (const bool sorted : {false, true}) {
    const std::string o = sorted ? "sorted" : "random";
    add("BM_EvalD1_" + o + "/scrubplan", BM_EvalD1<Impl::scrubplan>, sorted);
    add("BM_EvalD1_" + o + "/evaluator", BM_EvalD1<Impl::evaluator>, sorted);
    add("BM_EvalD1_" + o + "/scrubplan_float", BM_EvalD1<Impl::scrubplan_float>, sorted);
    add("BM_EvalD1_" + o + "/eigen_dyn", BM_EvalD1<Impl::eigen_dyn>, sorted);
    add("BM_EvalD1_" + o + "/eigen_deg3", BM_EvalD1<Impl::eigen_deg3>, sorted);
  }
  return true;
}();

}  // namespace
