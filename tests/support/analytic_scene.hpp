// Analytic scenes for tests: organized clouds ray-cast exactly from spheres, cylinders and
// planes through a pinhole camera, with their true normals. The truth of the normal and
// region tests: nothing here uses scrubplan's estimators.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <random>
#include <vector>

#include "scrubplan/surface/camera.hpp"
#include "scrubplan/surface/cloud.hpp"

namespace scrubplan::test {

// A D435-like camera (fx = fy = 615) with a smaller w × h image, principal point at the centre.
inline PinholeIntrinsics<double> small_camera(std::size_t w, std::size_t h) {
  auto K = PinholeIntrinsics<double>::d435_like();
  K.width = w;
  K.height = h;
  K.cx = (double(w) - 1) / 2;
  K.cy = (double(h) - 1) / 2;
  return K;
}

struct Hit {
  double t;
  Eigen::Vector3d normal;  // outward unit normal of the surface hit
};

// A surface is a function ray (origin 0, direction d) → nearest hit with t > 0.
struct Sphere {
  Eigen::Vector3d centre;
  double radius;
  std::optional<Hit> operator()(const Eigen::Vector3d& d) const {
    // |t d − c|² = R²  →  t² (d·d) − 2 t (d·c) + c·c − R² = 0.
    const double a = d.dot(d), b = d.dot(centre), c = centre.dot(centre) - radius * radius;
    const double disc = b * b - a * c;
    if (disc < 0) return std::nullopt;
    const double t = (b - std::sqrt(disc)) / a;
    if (t <= 0) return std::nullopt;
    return Hit{t, (t * d - centre) / radius};
  }
};

// A vertical (camera −y axis) cylinder through `centre` with the given radius, limited to
// |y − centre.y| ≤ half_height.
struct Cylinder {
  Eigen::Vector3d centre;
  double radius;
  double half_height;
  std::optional<Hit> operator()(const Eigen::Vector3d& d) const {
    const double a = d.x() * d.x() + d.z() * d.z();
    const double b = d.x() * centre.x() + d.z() * centre.z();
    const double c = centre.x() * centre.x() + centre.z() * centre.z() - radius * radius;
    const double disc = b * b - a * c;
    if (disc < 0 || a == 0) return std::nullopt;
    const double t = (b - std::sqrt(disc)) / a;
    if (t <= 0) return std::nullopt;
    const Eigen::Vector3d p = t * d;
    if (std::abs(p.y() - centre.y()) > half_height) return std::nullopt;
    Eigen::Vector3d n(p.x() - centre.x(), 0, p.z() - centre.z());
    return Hit{t, n / radius};
  }
};

// The plane n·p = offset (n unit, facing the camera side chosen by the caller).
struct Plane {
  Eigen::Vector3d normal;
  double offset;
  std::optional<Hit> operator()(const Eigen::Vector3d& d) const {
    const double den = normal.dot(d);
    if (den == 0) return std::nullopt;
    const double t = offset / den;
    if (t <= 0) return std::nullopt;
    return Hit{t, normal};
  }
};

struct Render {
  PointCloud<double> cloud;            // camera frame, NaN where nothing is hit
  std::vector<Eigen::Vector3d> truth;  // true normal per pixel turned toward the camera, 0 if none
};

// Ray-casts the nearest of `surfaces` at every pixel centre.
template <typename... S>
Render ray_cast(const PinholeIntrinsics<double>& K, const S&... surfaces) {
  Render r{PointCloud<double>(K.width, K.height),
           std::vector<Eigen::Vector3d>(K.width * K.height, Eigen::Vector3d::Zero())};
  for (std::size_t v = 0; v < K.height; ++v) {
    for (std::size_t u = 0; u < K.width; ++u) {
      const Eigen::Vector3d d((double(u) - K.cx) / K.fx, (double(v) - K.cy) / K.fy, 1.0);
      std::optional<Hit> best;
      const auto consider = [&](const auto& s) {
        const auto h = s(d);
        if (h && (!best || h->t < best->t)) best = h;
      };
      (consider(surfaces), ...);
      if (!best) continue;
      const Eigen::Vector3d p = best->t * d;
      r.cloud.points[v * K.width + u] = p;
      Eigen::Vector3d n = best->normal;
      if (n.dot(-p) < 0) n = -n;
      r.truth[v * K.width + u] = n;
    }
  }
  return r;
}

// Axial depth noise and holes: each valid point scaled along its ray by 1 + N(0, σ)/z (σ in m
// along z) or, with probability `holes`, made NaN. Deterministic for a seed.
inline void add_noise_and_holes(PointCloud<double>& cloud, double sigma, double holes,
                                std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (auto& p : cloud.points) {
    if (!p.allFinite()) continue;
    if (u01(rng) < holes) {
      p.setConstant(std::numeric_limits<double>::quiet_NaN());
      continue;
    }
    p *= 1.0 + noise(rng) / p.z();
  }
}

}  // namespace scrubplan::test
