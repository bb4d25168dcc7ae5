// magcal/core/normalization.hpp - the affine change of units every batch fitter works in.
//
// Raw magnetometer counts of several thousand make x^2 of order 1e7 next to constant terms of order
// 1: the normal equations of an algebraic fit then lose most of their digits. Every batch fitter
// therefore works on x_n = (x - center) / scale with center = the sample mean and scale = the RMS
// distance from it (about the field radius), and maps its result back. A calibration found in
// normalised units (b_n, W_n, F_n) is, in input units, b = center + scale * b_n, W = W_n, F =
// scale * F_n (W is dimensionless and unchanged).
#pragma once

#include <cmath>
#include <cstddef>
#include <span>

#include "magcal/core/calibration.hpp"

namespace magcal::core {

template <typename Scalar>
struct Normalization {
  Vector3<Scalar> center = Vector3<Scalar>::Zero();  ///< input units
  Scalar scale = Scalar(1);                          ///< input units per normalised unit, > 0

  Vector3<Scalar> to_normalized(const Vector3<Scalar>& x) const { return (x - center) / scale; }

  /// Maps a calibration fitted in normalised units back to input units.
  Calibration<Scalar> to_input_units(const Calibration<Scalar>& c_n) const {
    Calibration<Scalar> c = c_n;
    c.hard_iron = center + scale * c_n.hard_iron;
    c.field_strength = scale * c_n.field_strength;
    return c;
  }

  /// Maps a calibration in input units to normalised units (inverse of to_input_units).
  Calibration<Scalar> to_normalized(const Calibration<Scalar>& c) const {
    Calibration<Scalar> c_n = c;
    c_n.hard_iron = (c.hard_iron - center) / scale;
    c_n.field_strength = c.field_strength / scale;
    return c_n;
  }
};

/// True when every coordinate of every sample is finite.
template <typename Scalar>
bool all_finite(std::span<const Vector3<Scalar>> samples) {
  for (const auto& x : samples)
    if (!x.allFinite()) return false;
  return true;
}

/// Mean and RMS spread of the samples (two passes, no allocation). Returns false when there are
/// no samples, a sample is not finite, or all samples are identical (scale 0).
template <typename Scalar>
bool compute_normalization(std::span<const Vector3<Scalar>> samples, Normalization<Scalar>* out) {
  if (samples.empty()) return false;
  // Accumulate in double when Scalar is float so that 1e6 samples keep their digits.
  using Acc = decltype(Scalar() + 0.0);
  Eigen::Matrix<Acc, 3, 1> sum = Eigen::Matrix<Acc, 3, 1>::Zero();
  for (const auto& x : samples) {
    if (!x.allFinite()) return false;
    sum += x.template cast<Acc>();
  }
  const Eigen::Matrix<Acc, 3, 1> mean = sum / static_cast<Acc>(samples.size());
  Acc sq = 0;
  for (const auto& x : samples) sq += (x.template cast<Acc>() - mean).squaredNorm();
  const Acc rms = std::sqrt(sq / static_cast<Acc>(samples.size()));
  if (!(rms > 0) || !std::isfinite(rms)) return false;
  out->center = mean.template cast<Scalar>();
  out->scale = static_cast<Scalar>(rms);
  return true;
}

}  // namespace magcal::core
