// magcal/core/geometry.hpp - the shape of a cloud of raw samples: can it support a calibration?
//
// A calibration needs samples that spread over a surface in three dimensions. ScatterAccumulator
// collects, in one pass and O(1) memory, the mean and the 3x3 scatter of the raw samples (input
// units); result() returns its principal axes and the standard deviation of the samples along each
// (the square roots of the scatter's eigenvalues, largest first):
//
//     spread(0) >= spread(1) >= spread(2),  axes.col(k) the direction of spread(k).
//
// Rotating a sensor through every orientation spreads the samples over an ellipsoid: three
// spreads of the order of the field. Turning it only about one axis (a level vehicle: yaw only)
// leaves them on a circle: the smallest spread is the sensor noise. Holding it still leaves a blob
// of noise.
//
// classify_geometry() compares each spread with the noise level sigma of the samples about the
// fitted surface (the residual standard deviation of a 3-D fit, input units), which the caller
// measures; a spread below `factor` sigma carries no information about that direction:
//
//     spread(0) <= factor sigma  -> kIdentical  (the samples are one point plus noise: static)
//     spread(1) <= factor sigma  -> kCollinear  (they vary along one line only)
//     spread(2) <= factor sigma  -> kPlanar     (they lie in one plane: only a 2-D offset fits)
//     otherwise                  -> kVolume
//
// A spread of zero (to 1e-9 of the largest) counts as no spread at any sigma. For Gaussian noise
// the thickness of a truly planar cloud is sigma itself; factor 3 (the default) leaves room for a
// noise estimate that a disturbance inflated (docs/quality.md: BROAD trial 32 is a volume at 4.8
// sigma).
#pragma once

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstddef>
#include <span>

#include "magcal/core/types.hpp"

namespace magcal::core {

enum class GeometryKind { kIdentical, kCollinear, kPlanar, kVolume };

constexpr const char* to_string(GeometryKind g) {
  switch (g) {
    case GeometryKind::kIdentical:
      return "identical";
    case GeometryKind::kCollinear:
      return "collinear";
    case GeometryKind::kPlanar:
      return "planar";
    case GeometryKind::kVolume:
      return "volume";
  }
  return "unknown";
}

struct SampleGeometry {
  std::size_t samples = 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();      ///< input units
  Eigen::Vector3d spread = Eigen::Vector3d::Zero();    ///< std dev along each axis, largest first
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();  ///< columns: principal directions
  bool finite = true;                                  ///< false when a sample was NaN or inf
};

/// Streaming mean and scatter (Welford's update in double, so that an offset of 1e6 next to a
/// spread of 1 keeps its digits). reset / update / result; no heap.
class ScatterAccumulator {
 public:
  void reset() { *this = ScatterAccumulator{}; }

  template <typename Scalar>
  void update(const Vector3<Scalar>& x) {
    const Eigen::Vector3d v = x.template cast<double>();
    if (!v.allFinite()) {
      finite_ = false;
      return;
    }
    ++n_;
    const Eigen::Vector3d d = v - mean_;
    mean_ += d / static_cast<double>(n_);
    m2_.noalias() += d * (v - mean_).transpose();
  }

  std::size_t samples() const { return n_; }

  SampleGeometry result() const {
    SampleGeometry g;
    g.samples = n_;
    g.mean = mean_;
    g.finite = finite_;
    if (n_ < 2) return g;
    const Eigen::Matrix3d cov = 0.5 * (m2_ + m2_.transpose()) / static_cast<double>(n_);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    for (int k = 0; k < 3; ++k) {  // eigenvalues come in increasing order
      g.spread(k) = std::sqrt(std::max(eig.eigenvalues()(2 - k), 0.0));
      g.axes.col(k) = eig.eigenvectors().col(2 - k);
    }
    // A right-handed frame: the plane normal of planar data is then axes.col(2) = col0 x col1.
    g.axes.col(2) = g.axes.col(0).cross(g.axes.col(1));
    return g;
  }

 private:
  std::size_t n_ = 0;
  Eigen::Vector3d mean_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d m2_ = Eigen::Matrix3d::Zero();
  bool finite_ = true;
};

template <typename Scalar>
SampleGeometry sample_geometry(std::span<const Vector3<Scalar>> samples) {
  ScatterAccumulator acc;
  for (const auto& x : samples) acc.update(x);
  return acc.result();
}

/// See the top of this file. noise_sigma >= 0, input units.
inline GeometryKind classify_geometry(const SampleGeometry& g, double noise_sigma,
                                      double factor = 3.0) {
  const double limit = factor * noise_sigma;
  // Rounding: a spread below 1e-9 of the largest is zero whatever the noise estimate.
  const double exact = 1e-9 * g.spread(0);
  if (!(g.spread(0) > limit) || !(g.spread(0) > 0)) return GeometryKind::kIdentical;
  if (!(g.spread(1) > limit) || !(g.spread(1) > exact)) return GeometryKind::kCollinear;
  if (!(g.spread(2) > limit) || !(g.spread(2) > exact)) return GeometryKind::kPlanar;
  return GeometryKind::kVolume;
}

}  // namespace magcal::core
