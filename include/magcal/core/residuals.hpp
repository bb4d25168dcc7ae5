// magcal/core/residuals.hpp - how well a calibration maps samples onto its sphere.
//
// The residual of a sample is e_i = |W (x_i - b)| - F, in the units of F. ResidualAccumulator is a
// streaming estimator (reset / update / result, O(1) memory); residual_stats() runs it over a span.
#pragma once

#include <cmath>
#include <cstddef>
#include <span>

#include "magcal/core/calibration.hpp"

namespace magcal::core {

template <typename Scalar>
struct ResidualStats {
  std::size_t samples = 0;
  Scalar rms = Scalar(0);          ///< sqrt(mean e_i^2), units of F
  Scalar mean = Scalar(0);         ///< mean e_i
  Scalar std_dev = Scalar(0);      ///< standard deviation of e_i (population)
  Scalar max_abs = Scalar(0);      ///< max |e_i|
  Scalar rms_percent = Scalar(0);  ///< 100 rms / F
  Scalar std_percent = Scalar(0);  ///< 100 std_dev / F
};

template <typename Scalar>
class ResidualAccumulator {
 public:
  explicit ResidualAccumulator(const Calibration<Scalar>& calibration) : cal_(calibration) {}
  void reset() { n_ = 0, sum_ = sum_sq_ = max_abs_ = 0; }
  void update(const Vector3<Scalar>& m_raw) {
    const double e = static_cast<double>(cal_.apply(m_raw).norm() - cal_.field_strength);
    if (!std::isfinite(e)) return;
    ++n_;
    sum_ += e;
    sum_sq_ += e * e;
    max_abs_ = std::fabs(e) > max_abs_ ? std::fabs(e) : max_abs_;
  }
  ResidualStats<Scalar> result() const {
    ResidualStats<Scalar> r;
    r.samples = n_;
    if (n_ == 0) return r;
    const double n = static_cast<double>(n_);
    const double mean = sum_ / n;
    const double ms = sum_sq_ / n;
    r.rms = static_cast<Scalar>(std::sqrt(ms));
    r.mean = static_cast<Scalar>(mean);
    r.std_dev = static_cast<Scalar>(std::sqrt(ms - mean * mean > 0 ? ms - mean * mean : 0.0));
    r.max_abs = static_cast<Scalar>(max_abs_);
    const double f = static_cast<double>(cal_.field_strength);
    r.rms_percent = static_cast<Scalar>(100.0 * std::sqrt(ms) / f);
    r.std_percent = static_cast<Scalar>(100.0 * static_cast<double>(r.std_dev) / f);
    return r;
  }

 private:
  Calibration<Scalar> cal_;
  std::size_t n_ = 0;
  double sum_ = 0, sum_sq_ = 0, max_abs_ = 0;
};

template <typename Scalar>
ResidualStats<Scalar> residual_stats(const Calibration<Scalar>& calibration,
                                     std::span<const Vector3<Scalar>> samples) {
  ResidualAccumulator<Scalar> acc(calibration);
  for (const auto& x : samples) acc.update(x);
  return acc.result();
}

}  // namespace magcal::core
