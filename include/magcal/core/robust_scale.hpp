// magcal/core/robust_scale.hpp - the geometric residual of a sample and a robust scale of many.
//
// geometric_residual(c, x) = (|W (x - b)| - F) / |W u|,  u = W (x - b) / |W (x - b)|:
// the first-order Euclidean distance of raw sample x from the calibration's ellipsoid
// {x : |W (x - b)| = F}, input units (what the ml fit minimises; ml_fit.hpp).
//
// median_abs_geometric_residual(samples, c): the median of |r_i| without storing the residuals
// (firmware tier: no heap), by histogram_median() over [0, 3 rms] (Chebyshev: at most 1/9 of the
// samples lie beyond 3 rms, so the median is inside). robust_sigma() = 1.4826 median, the
// standard deviation of Gaussian residuals, insensitive to up to half the samples being outliers.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>

#include "magcal/core/calibration.hpp"

namespace magcal::core {

/// See above. 0 for x = b.
template <typename Scalar>
Scalar geometric_residual(const Calibration<Scalar>& c, const Vector3<Scalar>& x_raw) {
  const Vector3<Scalar> y = c.soft_iron * (x_raw - c.hard_iron);
  const Scalar ny = y.norm();
  if (!(ny > Scalar(0))) return Scalar(0);
  return (ny - c.field_strength) / (c.soft_iron * (y / ny)).norm();
}

/// The median of value_of(x) over the samples, without storing the values: three passes of a
/// 256-bin histogram, each zooming into the bin that holds the median, starting from [lo, hi)
/// (values outside count below or above it: the median must lie inside). Exact to
/// (hi - lo) / 2^24. 0 for no samples. stride > 1 takes every stride-th sample only.
template <typename Scalar, typename ValueOf>
double histogram_median(std::span<const Vector3<Scalar>> samples, ValueOf value_of, double lo,
                        double hi, std::size_t stride = 1) {
  if (samples.empty() || !(hi > lo)) return lo;
  constexpr int kBins = 256;
  std::array<std::uint32_t, kBins> hist;
  double below = 0;  // samples under lo
  std::size_t used = 0;
  for (std::size_t i = 0; i < samples.size(); i += stride, ++used)
    if (value_of(samples[i]) < lo) ++below;
  const double half = 0.5 * static_cast<double>(used);
  for (int level = 0;; ++level) {
    hist.fill(0);
    const double width = (hi - lo) / kBins;
    for (std::size_t i = 0; i < samples.size(); i += stride) {
      const double v = value_of(samples[i]);
      if (!(v >= lo && v < hi)) continue;
      const int k = std::min(static_cast<int>((v - lo) / width), kBins - 1);
      ++hist[static_cast<std::size_t>(k)];
    }
    double cum = below;
    int k = 0;
    for (; k < kBins - 1 && cum + hist[static_cast<std::size_t>(k)] < half; ++k)
      cum += hist[static_cast<std::size_t>(k)];
    if (level == 2) {
      const double in_bin = hist[static_cast<std::size_t>(k)];
      return lo + k * width + (in_bin > 0 ? (half - cum) / in_bin : 0.5) * width;
    }
    below = cum;
    lo = lo + k * width;
    hi = lo + width;
  }
}

/// Samples a median looks at: all of them up to 65,536, else every stride-th (a median of 65,536
/// samples is within 0.5 % of the whole one's for any smooth distribution).
inline std::size_t median_stride(std::size_t n) {
  return n > 65536 ? n / 65536 + 1 : 1;
}

/// Median of |geometric_residual(c, x_i)|, in double (see above; over every median_stride()-th
/// sample); 0 for no samples.
template <typename Scalar>
double median_abs_geometric_residual(std::span<const Vector3<Scalar>> samples,
                                     const Calibration<Scalar>& c) {
  const Calibration<double> cd{c.hard_iron.template cast<double>(),
                               c.soft_iron.template cast<double>(),
                               static_cast<double>(c.field_strength), c.model};
  auto r_of = [&](const Vector3<Scalar>& x) {
    return std::fabs(geometric_residual<double>(cd, x.template cast<double>()));
  };
  if (samples.empty()) return 0;
  const std::size_t stride = median_stride(samples.size());
  double sum2 = 0;
  std::size_t used = 0;
  for (std::size_t i = 0; i < samples.size(); i += stride, ++used)
    sum2 += r_of(samples[i]) * r_of(samples[i]);
  const double hi = 3.0 * std::sqrt(sum2 / static_cast<double>(used));
  if (!(hi > 0) || !std::isfinite(hi)) return 0;
  return histogram_median(samples, r_of, 0.0, hi, stride);
}

/// A start that outliers cannot move far: the sphere centred on the coordinate-wise median of the
/// samples, of radius the median distance from it (W = I). Breakdown point 50 %: a minority of
/// samples, however far, shifts neither median by more than the spread of the others.
template <typename Scalar>
Calibration<Scalar> median_sphere(std::span<const Vector3<Scalar>> samples) {
  Calibration<Scalar> c;
  if (samples.empty()) return c;
  const std::size_t stride = median_stride(samples.size());
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (std::size_t i = 0; i < samples.size(); i += stride) {
    lo = lo.cwiseMin(samples[i].template cast<double>());
    hi = hi.cwiseMax(samples[i].template cast<double>());
  }
  Eigen::Vector3d centre;
  for (int k = 0; k < 3; ++k)
    centre(k) = histogram_median(
        samples, [k](const Vector3<Scalar>& x) { return static_cast<double>(x(k)); }, lo(k),
        std::nextafter(hi(k), INFINITY), stride);
  auto dist = [&](const Vector3<Scalar>& x) { return (x.template cast<double>() - centre).norm(); };
  const double reach = (hi - lo).norm();
  c.hard_iron = centre.cast<Scalar>();
  c.field_strength =
      static_cast<Scalar>(histogram_median(samples, dist, 0.0, reach * 1.0001, stride));
  return c;
}

/// 1.4826 * median |r|: the robust estimate of the residuals' standard deviation, input units.
template <typename Scalar>
double robust_sigma(std::span<const Vector3<Scalar>> samples, const Calibration<Scalar>& c) {
  return 1.482602218505602 * median_abs_geometric_residual(samples, c);
}

}  // namespace magcal::core
